//! The layering of every crate, checked against ARCHITECTURE.md: each crate's modules are listed
//! there from the ground floor up (in a fenced block tagged `layers`), and a module may use only the
//! modules listed before it (and its own submodules). That rules out import cycles and imports that
//! run up a layer. The check reads the sources: `use` trees and inline `crate::` / `super::` paths,
//! with comments and string literals removed; `crate::Name` re-exported at a crate's root resolves to
//! the module it comes from. Inline `mod tests { .. }` blocks are exempt: like the integration
//! tests, a unit test may use anything of its crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A crate's layers, as ARCHITECTURE.md lists them: (crate name, source folder, modules ground
/// floor first).
#[derive(Debug)]
struct Layers {
    krate: String,
    src: PathBuf,
    modules: Vec<String>,
}

fn layers_from_doc() -> Vec<Layers> {
    let doc = std::fs::read_to_string(Path::new(ROOT).join("ARCHITECTURE.md"))
        .expect("ARCHITECTURE.md at the workspace root");
    let mut out = Vec::new();
    let mut lines = doc.lines();
    while let Some(line) = lines.next() {
        if line.trim() != "```layers" {
            continue;
        }
        let head = lines.next().expect("a layers block names its crate");
        let mut it = head.split_whitespace();
        let krate = it.next().expect("crate name").to_string();
        let src = Path::new(ROOT).join(it.next().expect("source folder"));
        let mut modules = Vec::new();
        for l in lines.by_ref() {
            let l = l.trim();
            if l == "```" {
                break;
            }
            // "module    what it holds": the first word
            if let Some(m) = l.split_whitespace().next() {
                modules.push(m.to_string());
            }
        }
        out.push(Layers {
            krate,
            src,
            modules,
        });
    }
    out
}

/// Source text without comments, string and character literals (their content replaced by
/// nothing), so that only code remains.
fn strip(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c == b'r'
            && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
            && !prev_ident(b, i)
        {
            // raw string r"..." or r#"..."#
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(c as char);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|k| b.get(j + 1 + k) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == b'\'' {
            // a char literal ('x', '\n', '\u{..}') or a lifetime ('a)
            let close = if b.get(i + 1) == Some(&b'\\') {
                b[i + 2..]
                    .iter()
                    .position(|&x| x == b'\'')
                    .map(|p| i + 2 + p)
            } else if b.get(i + 2) == Some(&b'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(e) => {
                    out.push_str("' '");
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c as char);
            i += 1;
        }
    }
    out
}

fn prev_ident(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Path, // ::
    Punct(char),
}

fn tokens(code: &str) -> Vec<Tok> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_alphabetic() || c == b'_' {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push(Tok::Ident(code[s..i].to_string()));
        } else if c == b':' && b.get(i + 1) == Some(&b':') {
            out.push(Tok::Path);
            i += 2;
        } else if c.is_ascii_whitespace() {
            i += 1;
        } else {
            out.push(Tok::Punct(c as char));
            i += 1;
        }
    }
    out
}

/// The paths of a `use` tree starting at `toks[*i]`, each as its segments.
fn use_tree(toks: &[Tok], i: &mut usize, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = prefix.to_vec();
    loop {
        match toks.get(*i) {
            Some(Tok::Ident(s)) if s == "as" => {
                *i += 2; // the alias
                out.push(path);
                return;
            }
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                *i += 1;
            }
            Some(Tok::Path) => *i += 1,
            Some(Tok::Punct('{')) => {
                *i += 1;
                loop {
                    use_tree(toks, i, &path, out);
                    match toks.get(*i) {
                        Some(Tok::Punct(',')) => {
                            *i += 1;
                            if toks.get(*i) == Some(&Tok::Punct('}')) {
                                *i += 1;
                                return;
                            }
                        }
                        Some(Tok::Punct('}')) => {
                            *i += 1;
                            return;
                        }
                        _ => return,
                    }
                }
            }
            Some(Tok::Punct('*')) => {
                *i += 1;
                out.push(path);
                return;
            }
            _ => {
                out.push(path);
                return;
            }
        }
    }
}

/// Every path a file refers to: `use` trees (expanded), and inline paths that start with `crate`,
/// `super` or `self`. Inside an inline module (`mod tests { .. }`), a leading `super` names the
/// file's own module, so it is dropped there.
fn paths(code: &str) -> Vec<Vec<String>> {
    let toks = tokens(code);
    let mut out = Vec::new();
    // brace depths at which inline modules opened
    let mut inline: Vec<usize> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < toks.len() {
        let before = out.len();
        match &toks[i] {
            Tok::Punct('{') => {
                depth += 1;
                i += 1;
            }
            Tok::Punct('}') => {
                if inline.last() == Some(&depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
                i += 1;
            }
            // an inline test module may use anything of its crate, as the integration tests do:
            // skip it
            Tok::Ident(s)
                if s == "mod"
                    && toks.get(i + 1) == Some(&Tok::Ident("tests".into()))
                    && toks.get(i + 2) == Some(&Tok::Punct('{')) =>
            {
                let mut d = 0usize;
                i += 2;
                while i < toks.len() {
                    match toks[i] {
                        Tok::Punct('{') => d += 1,
                        Tok::Punct('}') => {
                            d -= 1;
                            if d == 0 {
                                i += 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                    i += 1;
                }
            }
            Tok::Ident(s)
                if s == "mod"
                    && matches!(toks.get(i + 1), Some(Tok::Ident(_)))
                    && toks.get(i + 2) == Some(&Tok::Punct('{')) =>
            {
                depth += 1;
                inline.push(depth);
                i += 3;
            }
            Tok::Ident(s) if s == "use" => {
                i += 1;
                if toks.get(i) == Some(&Tok::Path) {
                    i += 1;
                }
                use_tree(&toks, &mut i, &[], &mut out);
            }
            Tok::Ident(s)
                if (s == "crate" || s == "super" || s == "self")
                    && toks.get(i + 1) == Some(&Tok::Path)
                    && !(i > 0 && toks[i - 1] == Tok::Path) =>
            {
                let mut p = vec![s.clone()];
                let mut j = i + 1;
                while toks.get(j) == Some(&Tok::Path) {
                    match toks.get(j + 1) {
                        Some(Tok::Ident(x)) => {
                            p.push(x.clone());
                            j += 2;
                        }
                        _ => break,
                    }
                }
                out.push(p);
                i = j;
            }
            _ => i += 1,
        }
        // inside inline modules, as many leading `super`s as there are levels name the file's module
        for p in &mut out[before..] {
            for _ in 0..inline.len() {
                if p.first().is_some_and(|s| s == "super") {
                    p[0] = "self".into();
                    if p.get(1).is_some_and(|s| s == "super") {
                        p.remove(0);
                    }
                }
            }
        }
    }
    out
}

/// The module path of a source file (`src/integrate/rodas4.rs` -> `integrate::rodas4`; the crate
/// root is the empty path).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("inside src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs").to_string();
    if !matches!(stem.as_str(), "mod" | "lib" | "main") {
        parts.push(stem);
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("a source folder") {
        let p = e.expect("a directory entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The crate-root names re-exported from a module: `pub use a::b::{X, Y}` in lib.rs gives
/// X -> a::b, Y -> a::b.
fn root_reexports(root_code: &str) -> BTreeMap<String, Vec<String>> {
    let mut map = BTreeMap::new();
    let toks = tokens(root_code);
    let mut i = 0;
    while i + 1 < toks.len() {
        if toks[i] == Tok::Ident("pub".into()) && toks[i + 1] == Tok::Ident("use".into()) {
            let mut j = i + 2;
            let mut ps = Vec::new();
            use_tree(&toks, &mut j, &[], &mut ps);
            for p in ps {
                if let Some((name, module)) = p.split_last() {
                    let module: Vec<String> = module
                        .iter()
                        .filter(|s| s.as_str() != "crate")
                        .cloned()
                        .collect();
                    map.insert(name.clone(), module);
                }
            }
            i = j;
        } else {
            i += 1;
        }
    }
    map
}

/// The index of the layer a module path belongs to: its longest listed prefix. `None` for the
/// crate root (the ground under every layer) and for paths outside the crate.
fn layer(modules: &[String], path: &[String]) -> Option<usize> {
    (1..=path.len()).rev().find_map(|n| {
        let p = path[..n].join("::");
        modules.iter().position(|m| *m == p)
    })
}

#[test]
fn every_crate_imports_only_downwards() {
    let all = layers_from_doc();
    let names: BTreeSet<&str> = all.iter().map(|l| l.krate.as_str()).collect();
    for krate in [
        "tendon_joint",
        "tendon_joint_cli",
        "tendon_joint_bridge",
        "modeldescription",
        "tendon_joint_fmu",
        "xtask",
    ] {
        assert!(
            names.contains(krate),
            "ARCHITECTURE.md has no layers block for {krate}"
        );
    }
    let mut problems = Vec::new();
    for l in &all {
        let mut files = Vec::new();
        rust_files(&l.src, &mut files);
        files.sort();
        let roots: Vec<&PathBuf> = files
            .iter()
            .filter(|f| module_of(&l.src, f).is_empty())
            .collect();
        let mut reexports = BTreeMap::new();
        for r in &roots {
            reexports.extend(root_reexports(&strip(
                &std::fs::read_to_string(r).expect("readable"),
            )));
        }
        let mut seen = BTreeSet::new();
        for f in &files {
            let module = module_of(&l.src, f);
            if module.is_empty() {
                continue;
            }
            let Some(me) = layer(&l.modules, &module) else {
                problems.push(format!(
                    "{}: module {} is in no layer of ARCHITECTURE.md",
                    f.display(),
                    module.join("::")
                ));
                continue;
            };
            seen.insert(me);
            let code = strip(&std::fs::read_to_string(f).expect("readable"));
            // a module's own children are named without a prefix in its `use` lines
            let dir = if f.file_name().is_some_and(|n| n == "mod.rs") {
                f.parent().map(Path::to_path_buf)
            } else {
                None
            };
            let children: BTreeSet<String> = dir
                .iter()
                .flat_map(|d| std::fs::read_dir(d).expect("a folder"))
                .filter_map(|e| {
                    let p = e.ok()?.path();
                    let n = p.file_stem()?.to_string_lossy().into_owned();
                    (n != "mod").then_some(n)
                })
                .collect();
            for p in paths(&code) {
                let Some(first) = p.first() else { continue };
                let target: Vec<String> = match first.as_str() {
                    "crate" => {
                        let rest = p[1..].to_vec();
                        match rest.first().and_then(|n| reexports.get(n)) {
                            Some(m) if !l.modules.iter().any(|x| x == &rest[0]) => m.clone(),
                            _ => rest,
                        }
                    }
                    "super" => {
                        let mut base = module.clone();
                        let mut k = 0;
                        while p.get(k).is_some_and(|s| s == "super") {
                            // from a non-mod.rs file, `super` is the parent of its module
                            base.pop();
                            k += 1;
                        }
                        base.extend(p[k..].iter().cloned());
                        base
                    }
                    "self" => {
                        let mut base = module.clone();
                        base.extend(p[1..].iter().cloned());
                        base
                    }
                    c if children.contains(c) => {
                        let mut base = module.clone();
                        base.extend(p.iter().cloned());
                        base
                    }
                    _ => continue,
                };
                let Some(there) = layer(&l.modules, &target) else {
                    continue; // the crate root (Vec3, ...) or a name outside the crate
                };
                let own_child = target.len() > module.len() && target[..module.len()] == module[..];
                if there > me && !own_child {
                    problems.push(format!(
                        "{}: {} ({}) uses {} ({}), which ARCHITECTURE.md lists above it",
                        f.display(),
                        module.join("::"),
                        l.modules[me],
                        p.join("::"),
                        l.modules[there]
                    ));
                }
            }
        }
        for (i, m) in l.modules.iter().enumerate() {
            if !seen.contains(&i) {
                problems.push(format!(
                    "ARCHITECTURE.md lists {m} in {}, but no file of {} is that module",
                    l.krate,
                    l.src.display()
                ));
            }
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

#[test]
fn the_checker_sees_use_trees_and_inline_paths() {
    let code = strip(
        r#"
        use crate::geometry::{kinematics::{moment_arms, tendon_geometry}, Layout};
        use super::state::StateVector as Y;
        // use crate::analysis::nothing;
        fn f() { let s = "crate::control::x"; crate::integrate::choose(p, 'a'); }
        mod inner { use super::*; fn g() { super::super::z(); } }
        mod tests { use crate::analysis::anything; }
        "#,
    );
    let p: Vec<String> = paths(&code).iter().map(|p| p.join("::")).collect();
    assert_eq!(
        p,
        [
            "crate::geometry::kinematics::moment_arms",
            "crate::geometry::kinematics::tendon_geometry",
            "crate::geometry::Layout",
            "super::state::StateVector",
            "crate::integrate::choose",
            "self",
            "super::z",
        ]
    );
    let modules: Vec<String> = ["geometry::kinematics", "geometry", "integrate"]
        .map(String::from)
        .to_vec();
    assert_eq!(
        layer(&modules, &["geometry".into(), "Layout".into()]),
        Some(1)
    );
    assert_eq!(
        layer(
            &modules,
            &["geometry".into(), "kinematics".into(), "x".into()]
        ),
        Some(0)
    );
    assert_eq!(layer(&modules, &["Vec3".into()]), None);
}
