//! Layout files (feature `files`): TOML or JSON, `radius` (m) and `origins` / `insertions` as
//! `[x, y, z]` rows (m), as `tendon-joint layout --save` writes them. A file is refused, naming the
//! file, when it cannot be read or parsed, or when its layout is refused: by the geometric checks of
//! [`Layout::new`], or because the tendons have no force closure at home (eq. 8).

use crate::geometry::layout::LayoutFile;
use crate::geometry::{Layout, LayoutError};
use crate::statics::require_closure_at_home;
use std::path::Path;

/// Errors from loading or saving a layout file.
#[derive(Debug, thiserror::Error)]
pub enum LayoutFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML/JSON for a layout.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said.
        message: String,
    },
    /// The file parsed but the layout is refused.
    #[error("{path}: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// Why.
        source: LayoutError,
    },
}

/// Why layout text (not a file) was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutTextError {
    /// Not valid TOML/JSON for a layout; the parser's message.
    #[error("{0}")]
    Parse(String),
    /// The layout is refused.
    #[error(transparent)]
    Invalid(#[from] LayoutError),
}

/// The line (from 1) of byte offset `at` in `text`.
pub(crate) fn line_of(text: &str, at: usize) -> usize {
    1 + text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
}

/// A TOML parser's error on `text` as `line N: message` (without a position, the message).
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(s) => format!("line {}: {}", line_of(text, s.start), e.message()),
        None => e.message().to_string(),
    }
}

/// A layout from a file's content, with the force-closure check files add to [`Layout::new`].
fn checked(file: LayoutFile) -> Result<Layout, LayoutError> {
    let layout = Layout::try_from(file)?;
    require_closure_at_home(&layout)?;
    Ok(layout)
}

impl Layout {
    /// Parses a layout from TOML text (`radius = ...`, `origins = [[x,y,z],...]`, `insertions = [...]`, m).
    pub fn from_toml_str(s: &str) -> Result<Self, LayoutTextError> {
        let file: LayoutFile =
            toml::from_str(s).map_err(|e| LayoutTextError::Parse(toml_message(s, &e)))?;
        Ok(checked(file)?)
    }
    /// The layout as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a layout serialises to TOML")
    }
    /// Parses a layout from JSON text (`{"radius": r, "origins": [[x,y,z],...], "insertions": [...]}`, m).
    pub fn from_json_str(s: &str) -> Result<Self, LayoutTextError> {
        let file: LayoutFile =
            serde_json::from_str(s).map_err(|e| LayoutTextError::Parse(e.to_string()))?;
        Ok(checked(file)?)
    }
    /// The layout as JSON text.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).expect("a layout serialises to JSON")
    }

    /// Loads a layout from a `.toml` or `.json` file (by extension; anything else is tried as TOML).
    pub fn load(path: &Path) -> Result<Self, LayoutFileError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| LayoutFileError::Io {
            path: p.clone(),
            source,
        })?;
        let json = path.extension().is_some_and(|e| e == "json");
        let parsed = if json {
            serde_json::from_str::<LayoutFile>(&text).map_err(|e| e.to_string())
        } else {
            toml::from_str::<LayoutFile>(&text).map_err(|e| toml_message(&text, &e))
        };
        let file = parsed.map_err(|message| LayoutFileError::Parse {
            path: p.clone(),
            message,
        })?;
        checked(file).map_err(|source| LayoutFileError::Invalid { path: p, source })
    }

    /// Saves the layout as `.json` or `.toml` (by extension).
    pub fn save(&self, path: &Path) -> Result<(), LayoutFileError> {
        let text = if path.extension().is_some_and(|e| e == "json") {
            self.to_json_string()
        } else {
            self.to_toml_string()
        };
        std::fs::write(path, text).map_err(|source| LayoutFileError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}
