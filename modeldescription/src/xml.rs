//! modelDescription.xml for FMI 2.0 and FMI 3.0, generated from the [`Table`](crate::Table) with quick-xml.

use crate::{
    table, table_of, Causality, ModelKind, Start, Table, VarType, Variable, DEFAULT_START_TIME,
    DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, FLOAT_TYPES, LOG_CATEGORIES, N_EVENT_INDICATORS, UNITS,
};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;

pub use crate::kind::MODEL_DESCRIPTION;

/// `generationTool` attribute.
pub const GENERATION_TOOL: &str =
    concat!("tendon-joint modeldescription ", env!("CARGO_PKG_VERSION"));

/// The SSP namespace of parameter values (`.ssv` files, SSP 1.0).
pub const SSV_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The SSP namespace of common elements (units).
pub const SSC_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";

/// An SSP parameter set (`.ssv`, SSP 1.0, the file OMSimulator, libcosim and fmpy's SSP reader
/// take) named `name`, holding `vars` with their start values: Reals with their units (defined in
/// the file's `Units`), Booleans and Strings as such; a variable without a start value is left out.
pub fn ssv(name: &str, vars: &[Variable]) -> String {
    let mut x = Xml::new();
    x.start(
        "ssv:ParameterSet",
        &[
            ("xmlns:ssv", s(SSV_NAMESPACE)),
            ("xmlns:ssc", s(SSC_NAMESPACE)),
            ("version", s("1.0")),
            ("name", s(name)),
            ("generationTool", s(GENERATION_TOOL)),
        ],
    );
    x.start("ssv:Parameters", &[]);
    let mut used: Vec<&str> = Vec::new();
    for v in vars {
        let (element, mut attrs) = match &v.start {
            Some(Start::Real(r)) => ("ssv:Real", vec![("value", fmt_f64(*r))]),
            Some(Start::Boolean(b)) => ("ssv:Boolean", vec![("value", tf(*b))]),
            Some(Start::String(t)) => ("ssv:String", vec![("value", s(t))]),
            None => continue,
        };
        if let (Some(Start::Real(_)), Some(ft)) = (&v.start, &v.declared_type) {
            attrs.push(("unit", s(ft.unit)));
            if !used.contains(&ft.unit) {
                used.push(ft.unit);
            }
        }
        x.start(
            "ssv:Parameter",
            &[
                ("name", v.name.clone()),
                ("description", v.description.clone()),
            ],
        );
        x.empty(element, &attrs);
        x.end("ssv:Parameter");
    }
    x.end("ssv:Parameters");
    let units: Vec<_> = UNITS.iter().filter(|u| used.contains(&u.name)).collect();
    if !units.is_empty() {
        x.start("ssv:Units", &[]);
        for u in units {
            x.start("ssc:Unit", &[("name", s(u.name))]);
            let base: Vec<(&str, String)> = u.base.iter().map(|(k, e)| (*k, s(e))).collect();
            x.empty("ssc:BaseUnit", &base);
            x.end("ssc:Unit");
        }
        x.end("ssv:Units");
    }
    x.end("ssv:ParameterSet");
    x.finish()
}

/// Format an f64 as xs:double: the shortest representation that reads back to the same value.
pub fn fmt_f64(x: f64) -> String {
    format!("{x:?}")
}

/// An indented XML document written element by element (quick-xml); shared by every writer of
/// the crate.
pub(crate) struct Xml {
    w: Writer<Vec<u8>>,
}

impl Xml {
    pub(crate) fn new() -> Xml {
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
            .expect("writing to a Vec cannot fail");
        Xml { w }
    }
    pub(crate) fn start(&mut self, name: &str, attrs: &[(&str, String)]) {
        let mut e = BytesStart::new(name);
        for (k, v) in attrs {
            e.push_attribute((*k, v.as_str()));
        }
        self.w.write_event(Event::Start(e)).expect("Vec write");
    }
    pub(crate) fn empty(&mut self, name: &str, attrs: &[(&str, String)]) {
        let mut e = BytesStart::new(name);
        for (k, v) in attrs {
            e.push_attribute((*k, v.as_str()));
        }
        self.w.write_event(Event::Empty(e)).expect("Vec write");
    }
    /// A comment `<!-- text -->`; `text` must not hold `--`.
    pub(crate) fn comment(&mut self, text: &str) {
        debug_assert!(!text.contains("--"), "an XML comment cannot hold --");
        self.w
            .write_event(Event::Comment(BytesText::from_escaped(text)))
            .expect("Vec write");
    }
    pub(crate) fn end(&mut self, name: &str) {
        self.w
            .write_event(Event::End(BytesEnd::new(name)))
            .expect("Vec write");
    }
    pub(crate) fn finish(self) -> String {
        let mut s = String::from_utf8(self.w.into_inner()).expect("the writer only writes UTF-8");
        s.push('\n');
        s
    }
}

fn s<T: ToString>(x: T) -> String {
    x.to_string()
}

fn unit_definitions(x: &mut Xml) {
    x.start("UnitDefinitions", &[]);
    for u in UNITS {
        x.start("Unit", &[("name", s(u.name))]);
        let base: Vec<(&str, String)> = u.base.iter().map(|(k, e)| (*k, s(e))).collect();
        x.empty("BaseUnit", &base);
        for (name, factor) in u.display {
            x.empty(
                "DisplayUnit",
                &[("name", s(name)), ("factor", fmt_f64(*factor))],
            );
        }
        x.end("Unit");
    }
    x.end("UnitDefinitions");
}

fn log_categories(x: &mut Xml) {
    x.start("LogCategories", &[]);
    for (name, description) in LOG_CATEGORIES {
        x.empty(
            "Category",
            &[("name", s(name)), ("description", s(description))],
        );
    }
    x.end("LogCategories");
}

fn default_experiment(x: &mut Xml) {
    x.empty(
        "DefaultExperiment",
        &[
            ("startTime", fmt_f64(DEFAULT_START_TIME)),
            ("stopTime", fmt_f64(DEFAULT_STOP_TIME)),
            ("stepSize", fmt_f64(DEFAULT_STEP_SIZE)),
        ],
    );
}

/// Attributes common to FMI 2.0 `ScalarVariable` and FMI 3.0 `Float64`/`Boolean`.
fn variable_attrs(v: &Variable) -> Vec<(&'static str, String)> {
    let mut a = vec![
        ("name", v.name.clone()),
        ("valueReference", s(v.value_reference)),
        ("description", v.description.clone()),
        ("causality", s(v.causality.as_str())),
        ("variability", s(v.variability.as_str())),
    ];
    if let Some(i) = v.initial {
        a.push(("initial", s(i.as_str())));
    }
    a
}

/// FMI 3.0 `TypeDefinitions`: the types the table's variables declare, in [`FLOAT_TYPES`] order.
fn type_definitions(x: &mut Xml, t: &Table) {
    let used: Vec<_> = FLOAT_TYPES
        .iter()
        .filter(|ty| t.variables().iter().any(|v| v.declared_type == Some(**ty)))
        .collect();
    if used.is_empty() {
        return;
    }
    x.start("TypeDefinitions", &[]);
    for ty in used {
        let mut a = vec![("name", s(ty.name)), ("unit", s(ty.unit))];
        if let Some(d) = ty.display_unit {
            a.push(("displayUnit", s(d)));
        }
        if let Some(n) = ty.nominal {
            a.push(("nominal", fmt_f64(n)));
        }
        x.empty("Float64Type", &a);
    }
    x.end("TypeDefinitions");
}

/// How a Real variable gives its unit, display unit and nominal.
#[derive(Clone, Copy, PartialEq)]
enum Units {
    /// FMI 2.0: as attributes of its `Real` element.
    Inline,
    /// FMI 3.0: `declaredType`, the name of a `Float64Type` of `TypeDefinitions`.
    Declared,
}

/// Attributes of the type element (FMI 2.0 `Real`) or the type part of FMI 3.0 `Float64`.
/// `derivative` is the attribute value (FMI 2.0: 1-based index, FMI 3.0: value reference).
fn type_attrs(
    v: &Variable,
    units: Units,
    derivative: Option<String>,
) -> Vec<(&'static str, String)> {
    let mut a = Vec::new();
    match (units, v.declared_type) {
        (Units::Declared, Some(ty)) => a.push(("declaredType", s(ty.name))),
        (Units::Inline, Some(ty)) => {
            a.push(("unit", s(ty.unit)));
            if let Some(u) = ty.display_unit {
                a.push(("displayUnit", s(u)));
            }
        }
        (_, None) => {}
    }
    if let Some(m) = v.min {
        a.push(("min", fmt_f64(m)));
    }
    if let Some(m) = v.max {
        a.push(("max", fmt_f64(m)));
    }
    if let (Units::Inline, Some(m)) = (units, v.nominal()) {
        a.push(("nominal", fmt_f64(m)));
    }
    match v.start {
        Some(Start::Real(x)) => a.push(("start", fmt_f64(x))),
        Some(Start::Boolean(b)) => a.push(("start", s(b))),
        // FMI 2.0 `<String start=..>`; FMI 3.0 takes a `<Start value=..>` child instead
        Some(Start::String(v)) => a.push(("start", s(v))),
        None => {}
    }
    if let Some(d) = derivative {
        a.push(("derivative", d));
    }
    a
}

fn join(v: &[u32]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The FMI 2.0 modelDescription.xml.
pub fn fmi2() -> String {
    fmi2_for(table())
}

/// The FMI 2.0 modelDescription.xml of any model.
pub fn fmi2_of(kind: ModelKind) -> String {
    fmi2_for(table_of(kind))
}

/// The FMI 3.0 modelDescription.xml of any model.
pub fn fmi3_of(kind: ModelKind) -> String {
    fmi3_for(table_of(kind))
}

fn tf(b: bool) -> String {
    s(if b { "true" } else { "false" })
}

fn fmi2_for(t: &Table) -> String {
    let vars = t.variables();
    // FMI 2.0 refers to variables by 1-based position.
    let index = |vr: u32| t.index_of(vr).expect("vr in table") + 1;
    let indices = |vrs: &[u32]| {
        let mut i: Vec<u32> = vrs.iter().map(|&v| index(v) as u32).collect();
        i.sort_unstable();
        join(&i)
    };
    let kind = t.kind();
    let id = kind.identifier();
    let me = kind.model_exchange();
    let st = tf(kind.fmu_state());
    let mut x = Xml::new();
    let mut root = vec![
        ("fmiVersion", s("2.0")),
        ("modelName", s(id)),
        ("guid", s(t.token())),
        ("description", s(kind.description())),
        ("generationTool", s(GENERATION_TOOL)),
        ("variableNamingConvention", s("structured")),
    ];
    if me {
        root.push(("numberOfEventIndicators", s(N_EVENT_INDICATORS)));
    }
    x.start("fmiModelDescription", &root);
    if me {
        x.empty(
            "ModelExchange",
            &[
                ("modelIdentifier", s(id)),
                ("needsExecutionTool", s("false")),
                ("completedIntegratorStepNotNeeded", s("true")),
                ("canBeInstantiatedOnlyOncePerProcess", s("false")),
                ("canNotUseMemoryManagementFunctions", s("true")),
                ("canGetAndSetFMUstate", st.clone()),
                ("canSerializeFMUstate", st.clone()),
                ("providesDirectionalDerivative", s("false")),
            ],
        );
    }
    x.empty(
        "CoSimulation",
        &[
            ("modelIdentifier", s(id)),
            ("needsExecutionTool", s("false")),
            ("canHandleVariableCommunicationStepSize", s("true")),
            ("canInterpolateInputs", s("false")),
            ("maxOutputDerivativeOrder", s("0")),
            ("canRunAsynchronuously", s("false")),
            ("canBeInstantiatedOnlyOncePerProcess", s("false")),
            ("canNotUseMemoryManagementFunctions", s("true")),
            ("canGetAndSetFMUstate", st.clone()),
            ("canSerializeFMUstate", st),
            ("providesDirectionalDerivative", s("false")),
        ],
    );
    unit_definitions(&mut x);
    log_categories(&mut x);
    default_experiment(&mut x);

    x.start("ModelVariables", &[]);
    for v in vars {
        x.start("ScalarVariable", &variable_attrs(v));
        match v.var_type {
            VarType::Real => {
                let d = v.derivative_of.map(|vr| s(index(vr)));
                x.empty("Real", &type_attrs(v, Units::Inline, d));
            }
            VarType::Boolean => x.empty("Boolean", &type_attrs(v, Units::Inline, None)),
            VarType::String => x.empty("String", &type_attrs(v, Units::Inline, None)),
        }
        x.end("ScalarVariable");
    }
    x.end("ModelVariables");

    x.start("ModelStructure", &[]);
    x.start("Outputs", &[]);
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let deps = v
            .dependencies
            .as_deref()
            .expect("outputs have dependencies");
        x.empty(
            "Unknown",
            &[
                ("index", s(index(v.value_reference))),
                ("dependencies", indices(deps)),
            ],
        );
    }
    x.end("Outputs");
    if me {
        x.start("Derivatives", &[]);
        for vr in t.derivative_vrs() {
            let v = t.by_vr(vr).expect("derivative in table");
            let deps = v
                .dependencies
                .as_deref()
                .expect("derivatives have dependencies");
            x.empty(
                "Unknown",
                &[("index", s(index(vr))), ("dependencies", indices(deps))],
            );
        }
        x.end("Derivatives");
    }
    x.start("InitialUnknowns", &[]);
    for v in vars.iter().filter(|v| v.initial_dependencies.is_some()) {
        let deps = v.initial_dependencies.as_deref().expect("filtered");
        x.empty(
            "Unknown",
            &[
                ("index", s(index(v.value_reference))),
                ("dependencies", indices(deps)),
            ],
        );
    }
    x.end("InitialUnknowns");
    x.end("ModelStructure");
    x.end("fmiModelDescription");
    x.finish()
}

/// The FMI 3.0 modelDescription.xml.
pub fn fmi3() -> String {
    fmi3_for(table())
}

fn fmi3_for(t: &Table) -> String {
    let vars = t.variables();
    let sorted = |vrs: &[u32]| {
        let mut v = vrs.to_vec();
        v.sort_unstable();
        join(&v)
    };
    let kind = t.kind();
    let id = kind.identifier();
    let me = kind.model_exchange();
    let st = tf(kind.fmu_state());
    let mut x = Xml::new();
    x.start(
        "fmiModelDescription",
        &[
            ("fmiVersion", s("3.0")),
            ("modelName", s(id)),
            ("instantiationToken", s(t.token())),
            ("description", s(kind.description())),
            ("generationTool", s(GENERATION_TOOL)),
            ("variableNamingConvention", s("structured")),
        ],
    );
    if me {
        x.empty(
            "ModelExchange",
            &[
                ("modelIdentifier", s(id)),
                ("needsExecutionTool", s("false")),
                ("canBeInstantiatedOnlyOncePerProcess", s("false")),
                ("canGetAndSetFMUState", st.clone()),
                ("canSerializeFMUState", st.clone()),
                ("providesDirectionalDerivatives", s("false")),
                ("providesAdjointDerivatives", s("false")),
                ("providesPerElementDependencies", s("false")),
                ("needsCompletedIntegratorStep", s("false")),
                ("providesEvaluateDiscreteStates", s("false")),
            ],
        );
    }
    x.empty(
        "CoSimulation",
        &[
            ("modelIdentifier", s(id)),
            ("needsExecutionTool", s("false")),
            ("canBeInstantiatedOnlyOncePerProcess", s("false")),
            ("canGetAndSetFMUState", st.clone()),
            ("canSerializeFMUState", st),
            ("providesDirectionalDerivatives", s("false")),
            ("providesAdjointDerivatives", s("false")),
            ("providesPerElementDependencies", s("false")),
            ("canHandleVariableCommunicationStepSize", s("true")),
            ("maxOutputDerivativeOrder", s("0")),
            ("providesIntermediateUpdate", s("false")),
            ("mightReturnEarlyFromDoStep", s("false")),
            ("canReturnEarlyAfterIntermediateUpdate", s("false")),
            ("hasEventMode", s("false")),
            ("providesEvaluateDiscreteStates", s("false")),
        ],
    );
    unit_definitions(&mut x);
    type_definitions(&mut x, t);
    log_categories(&mut x);
    default_experiment(&mut x);

    x.start("ModelVariables", &[]);
    for v in vars {
        let mut a = variable_attrs(v);
        if let Some(Start::String(start)) = v.start {
            x.start("String", &a);
            x.empty("Start", &[("value", s(start))]);
            x.end("String");
            continue;
        }
        let d = v.derivative_of.map(s);
        a.extend(type_attrs(v, Units::Declared, d));
        match v.var_type {
            VarType::Real => x.empty("Float64", &a),
            VarType::Boolean => x.empty("Boolean", &a),
            VarType::String => x.empty("String", &a),
        }
    }
    x.end("ModelVariables");

    x.start("ModelStructure", &[]);
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let deps = v
            .dependencies
            .as_deref()
            .expect("outputs have dependencies");
        x.empty(
            "Output",
            &[
                ("valueReference", s(v.value_reference)),
                ("dependencies", sorted(deps)),
            ],
        );
    }
    for vr in t.derivative_vrs().into_iter().filter(|_| me) {
        let v = t.by_vr(vr).expect("derivative in table");
        let deps = v
            .dependencies
            .as_deref()
            .expect("derivatives have dependencies");
        x.empty(
            "ContinuousStateDerivative",
            &[("valueReference", s(vr)), ("dependencies", sorted(deps))],
        );
    }
    for v in vars.iter().filter(|v| v.initial_dependencies.is_some()) {
        let deps = v.initial_dependencies.as_deref().expect("filtered");
        x.empty(
            "InitialUnknown",
            &[
                ("valueReference", s(v.value_reference)),
                ("dependencies", sorted(deps)),
            ],
        );
    }
    for vr in t.event_indicator_vrs().iter().copied().filter(|_| me) {
        let v = t.by_vr(vr).expect("event indicator in table");
        let deps = v
            .dependencies
            .as_deref()
            .expect("event indicators have dependencies");
        x.empty(
            "EventIndicator",
            &[("valueReference", s(vr)), ("dependencies", sorted(deps))],
        );
    }
    x.end("ModelStructure");
    x.end("fmiModelDescription");
    x.finish()
}

#[cfg(test)]
mod tests {
    //! Parse the generated XML back (quick-xml reader) and check it against the table.
    use super::*;
    use crate::{Initial, Variability, MODEL_IDENTIFIER};
    use quick_xml::events::Event;
    use quick_xml::Reader;
    use std::collections::BTreeMap;

    #[derive(Debug, Clone)]
    struct Element {
        path: Vec<String>,
        name: String,
        attrs: BTreeMap<String, String>,
    }

    fn parse(xml: &str) -> Vec<Element> {
        let mut r = Reader::from_str(xml);
        let mut stack: Vec<String> = Vec::new();
        let mut out = Vec::new();
        loop {
            let ev = r.read_event().expect("well-formed XML");
            let (e, is_start) = match ev {
                Event::Start(e) => (e, true),
                Event::Empty(e) => (e, false),
                Event::End(_) => {
                    stack.pop();
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
            let mut attrs = BTreeMap::new();
            for a in e.attributes() {
                let a = a.expect("attribute");
                let k = String::from_utf8(a.key.as_ref().to_vec()).unwrap();
                let v = a.unescape_value().expect("escaped value").into_owned();
                assert!(
                    attrs.insert(k.clone(), v).is_none(),
                    "duplicate attribute {k}"
                );
            }
            out.push(Element {
                path: stack.clone(),
                name: name.clone(),
                attrs,
            });
            if is_start {
                stack.push(name);
            }
        }
        assert!(stack.is_empty(), "unbalanced XML");
        out
    }

    fn f(x: &str) -> f64 {
        x.parse().unwrap_or_else(|_| panic!("not a number: {x}"))
    }

    fn check_variable(
        v: &Variable,
        attrs: &BTreeMap<String, String>,
        type_attrs: &BTreeMap<String, String>,
    ) {
        assert_eq!(attrs["name"], v.name);
        assert_eq!(f(&attrs["valueReference"]) as u32, v.value_reference);
        assert_eq!(attrs["description"], v.description);
        assert_eq!(attrs["causality"], v.causality.as_str());
        assert_eq!(attrs["variability"], v.variability.as_str());
        assert_eq!(
            attrs.get("initial").map(String::as_str),
            v.initial.map(Initial::as_str)
        );
        assert_eq!(
            type_attrs.get("unit").map(String::as_str),
            v.unit(),
            "{}",
            v.name
        );
        assert_eq!(
            type_attrs.get("displayUnit").map(String::as_str),
            v.display_unit()
        );
        assert_eq!(type_attrs.get("min").map(|x| f(x)), v.min, "{}", v.name);
        assert_eq!(type_attrs.get("max").map(|x| f(x)), v.max, "{}", v.name);
        assert_eq!(
            type_attrs.get("nominal").map(|x| f(x)),
            v.nominal(),
            "{}",
            v.name
        );
        match v.start {
            Some(Start::Real(x)) => {
                assert_eq!(f(&type_attrs["start"]).to_bits(), x.to_bits(), "{}", v.name)
            }
            Some(Start::Boolean(b)) => assert_eq!(type_attrs["start"], b.to_string()),
            // FMI 2.0: a start attribute; FMI 3.0 writes a <Start value=..> child instead
            Some(Start::String(x)) => {
                if let Some(s) = type_attrs.get("start") {
                    assert_eq!(s, x, "{}", v.name)
                }
            }
            None => assert!(!type_attrs.contains_key("start"), "{}", v.name),
        }
        // Inputs, parameters need a start value; calculated variables must not have one.
        match v.initial {
            Some(Initial::Exact) => assert!(v.start.is_some(), "{}", v.name),
            Some(Initial::Calculated) => assert!(v.start.is_none(), "{}", v.name),
            None => {}
        }
        if v.causality == Causality::Input {
            assert!(v.start.is_some());
        }
        if v.causality == Causality::Parameter {
            assert_eq!(v.variability, Variability::Fixed);
        }
    }

    fn units_check(el: &[Element]) -> Vec<String> {
        let units: Vec<&Element> = el.iter().filter(|e| e.name == "Unit").collect();
        assert_eq!(units.len(), UNITS.len());
        for u in UNITS {
            assert!(
                units.iter().any(|e| e.attrs["name"] == u.name),
                "unit {}",
                u.name
            );
        }
        let display: Vec<String> = el
            .iter()
            .filter(|e| e.name == "DisplayUnit")
            .map(|e| e.attrs["name"].clone())
            .collect();
        assert!(display.contains(&"deg".to_string()));
        assert!(display.contains(&"mm".to_string()));
        let deg = el
            .iter()
            .find(|e| e.name == "DisplayUnit" && e.attrs["name"] == "deg")
            .unwrap();
        assert_eq!(f(&deg.attrs["factor"]), 180.0 / std::f64::consts::PI);
        units.iter().map(|e| e.attrs["name"].clone()).collect()
    }

    fn common_check(el: &[Element]) {
        let de = el.iter().find(|e| e.name == "DefaultExperiment").unwrap();
        assert_eq!(f(&de.attrs["startTime"]), 0.0);
        assert_eq!(f(&de.attrs["stopTime"]), 10.0);
        assert_eq!(f(&de.attrs["stepSize"]), 1e-3);
        let cats: Vec<&str> = el
            .iter()
            .filter(|e| e.name == "Category")
            .map(|e| e.attrs["name"].as_str())
            .collect();
        assert_eq!(cats, LOG_CATEGORIES.iter().map(|c| c.0).collect::<Vec<_>>());
        for kind in ["ModelExchange", "CoSimulation"] {
            let e = el
                .iter()
                .find(|e| e.name == kind)
                .unwrap_or_else(|| panic!("{kind}"));
            assert_eq!(e.attrs["modelIdentifier"], MODEL_IDENTIFIER);
        }
    }

    /// A Float64 variable's attributes with those of its declared type (FMI 3.0): the type's
    /// unit, displayUnit and nominal unless the variable gives its own.
    fn with_declared_type(
        el: &[Element],
        attrs: &BTreeMap<String, String>,
    ) -> BTreeMap<String, String> {
        let mut all = attrs.clone();
        if let Some(name) = attrs.get("declaredType") {
            let ty = el
                .iter()
                .find(|e| {
                    e.name == "Float64Type"
                        && e.path.last().map(String::as_str) == Some("TypeDefinitions")
                        && &e.attrs["name"] == name
                })
                .unwrap_or_else(|| panic!("declaredType {name} is not defined"));
            for (k, v) in &ty.attrs {
                if k != "name" {
                    all.entry(k.clone()).or_insert_with(|| v.clone());
                }
            }
        }
        all
    }

    fn parse_list(s: &str) -> Vec<u32> {
        s.split_whitespace().map(|x| x.parse().unwrap()).collect()
    }

    #[test]
    fn fmi2_reads_back_as_the_table() {
        let t = table();
        let xml = fmi2();
        let el = parse(&xml);
        let root = &el[0];
        assert_eq!(root.name, "fmiModelDescription");
        assert_eq!(root.attrs["fmiVersion"], "2.0");
        assert_eq!(root.attrs["guid"], t.token());
        assert_eq!(root.attrs["numberOfEventIndicators"], "4");
        common_check(&el);
        let unit_names = units_check(&el);
        for kind in ["ModelExchange", "CoSimulation"] {
            let e = el.iter().find(|e| e.name == kind).unwrap();
            assert_eq!(e.attrs["canGetAndSetFMUstate"], "true");
            assert_eq!(e.attrs["canSerializeFMUstate"], "true");
        }
        let cs = el.iter().find(|e| e.name == "CoSimulation").unwrap();
        assert_eq!(cs.attrs["canHandleVariableCommunicationStepSize"], "true");

        // Variables: each ScalarVariable is followed by its type element.
        let mut seen = 0;
        for (i, e) in el
            .iter()
            .enumerate()
            .filter(|(_, e)| e.name == "ScalarVariable")
        {
            let v = &t.variables()[seen];
            let ty = &el[i + 1];
            assert_eq!(
                ty.name,
                match v.var_type {
                    VarType::Real => "Real",
                    VarType::Boolean => "Boolean",
                    VarType::String => "String",
                }
            );
            check_variable(v, &e.attrs, &ty.attrs);
            if let Some(u) = v.unit() {
                assert!(unit_names.iter().any(|n| n == u));
            }
            match v.derivative_of {
                Some(state) => {
                    let idx: usize = ty.attrs["derivative"].parse().unwrap();
                    assert_eq!(t.variables()[idx - 1].value_reference, state);
                }
                None => assert!(!ty.attrs.contains_key("derivative")),
            }
            seen += 1;
        }
        assert_eq!(seen, t.variables().len());

        // ModelStructure.
        let to_vrs = |s: &str| -> Vec<u32> {
            parse_list(s)
                .iter()
                .map(|&i| t.variables()[i as usize - 1].value_reference)
                .collect()
        };
        let section = |name: &str| -> Vec<&Element> {
            el.iter()
                .filter(|e| e.name == "Unknown" && e.path.last().map(String::as_str) == Some(name))
                .collect()
        };
        let outputs = section("Outputs");
        let expected: Vec<&Variable> = t
            .variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        assert_eq!(outputs.len(), expected.len());
        for (u, v) in outputs.iter().zip(&expected) {
            assert_eq!(to_vrs(&u.attrs["index"]), vec![v.value_reference]);
            let mut d = v.dependencies.clone().unwrap();
            d.sort_unstable();
            let mut got = to_vrs(&u.attrs["dependencies"]);
            got.sort_unstable();
            assert_eq!(got, d, "{}", v.name);
        }
        let ders = section("Derivatives");
        assert_eq!(ders.len(), crate::N_STATES);
        for (u, vr) in ders.iter().zip(t.derivative_vrs()) {
            assert_eq!(to_vrs(&u.attrs["index"]), vec![vr]);
        }
        let init = section("InitialUnknowns");
        let expected: Vec<&Variable> = t
            .variables()
            .iter()
            .filter(|v| v.initial_dependencies.is_some())
            .collect();
        assert_eq!(init.len(), expected.len());
        let mut last = 0;
        for (u, v) in init.iter().zip(&expected) {
            let idx: usize = u.attrs["index"].parse().unwrap();
            assert!(idx > last, "InitialUnknowns sorted by index");
            last = idx;
            assert_eq!(to_vrs(&u.attrs["index"]), vec![v.value_reference]);
            let mut d = v.initial_dependencies.clone().unwrap();
            d.sort_unstable();
            let mut got = to_vrs(&u.attrs["dependencies"]);
            got.sort_unstable();
            assert_eq!(got, d, "{}", v.name);
            // Initial unknowns depend only on inputs and exact (parameter) values.
            for dep in got {
                let dv = t.by_vr(dep).unwrap();
                assert!(
                    dv.causality == Causality::Input || dv.initial == Some(Initial::Exact),
                    "{} depends on {}",
                    v.name,
                    dv.name
                );
            }
        }
        // The expected set of initial unknowns: outputs, states and derivatives (all calculated).
        for v in t.variables() {
            let must = v.causality == Causality::Output
                || v.derivative_of.is_some()
                || t.state_vrs().contains(&v.value_reference);
            assert_eq!(must, v.initial_dependencies.is_some(), "{}", v.name);
        }
    }

    #[test]
    fn fmi3_reads_back_as_the_table() {
        let t = table();
        let xml = fmi3();
        let el = parse(&xml);
        let root = &el[0];
        assert_eq!(root.attrs["fmiVersion"], "3.0");
        assert_eq!(root.attrs["instantiationToken"], t.token());
        common_check(&el);
        units_check(&el);
        for kind in ["ModelExchange", "CoSimulation"] {
            let e = el.iter().find(|e| e.name == kind).unwrap();
            assert_eq!(e.attrs["canGetAndSetFMUState"], "true");
            assert_eq!(e.attrs["canSerializeFMUState"], "true");
        }
        let vars: Vec<&Element> = el
            .iter()
            .filter(|e| e.path.last().map(String::as_str) == Some("ModelVariables"))
            .collect();
        assert_eq!(vars.len(), t.variables().len());
        for (e, v) in vars.iter().zip(t.variables()) {
            assert_eq!(
                e.name,
                match v.var_type {
                    VarType::Real => "Float64",
                    VarType::Boolean => "Boolean",
                    VarType::String => "String",
                }
            );
            // the unit, display unit and nominal only through declaredType
            for a in ["unit", "displayUnit", "nominal"] {
                assert!(!e.attrs.contains_key(a), "{}: {a} on the variable", v.name);
            }
            check_variable(v, &e.attrs, &with_declared_type(&el, &e.attrs));
            assert_eq!(
                e.attrs.get("derivative").map(|d| d.parse::<u32>().unwrap()),
                v.derivative_of
            );
        }
        let of = |name: &str| -> Vec<&Element> { el.iter().filter(|e| e.name == name).collect() };
        let outputs = of("Output");
        let expected: Vec<&Variable> = t
            .variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        assert_eq!(outputs.len(), expected.len());
        for (u, v) in outputs.iter().zip(&expected) {
            assert_eq!(
                parse_list(&u.attrs["valueReference"]),
                vec![v.value_reference]
            );
            let mut d = v.dependencies.clone().unwrap();
            d.sort_unstable();
            assert_eq!(parse_list(&u.attrs["dependencies"]), d);
        }
        let ders: Vec<u32> = of("ContinuousStateDerivative")
            .iter()
            .map(|e| parse_list(&e.attrs["valueReference"])[0])
            .collect();
        assert_eq!(ders, t.derivative_vrs().to_vec());
        let ev: Vec<u32> = of("EventIndicator")
            .iter()
            .map(|e| parse_list(&e.attrs["valueReference"])[0])
            .collect();
        assert_eq!(ev, t.event_indicator_vrs().to_vec());
        let init: Vec<u32> = of("InitialUnknown")
            .iter()
            .map(|e| parse_list(&e.attrs["valueReference"])[0])
            .collect();
        let expected: Vec<u32> = t
            .variables()
            .iter()
            .filter(|v| v.initial_dependencies.is_some())
            .map(|v| v.value_reference)
            .collect();
        assert_eq!(init, expected);
        assert_eq!(
            t.variables()
                .iter()
                .filter(|v| v.causality == Causality::Independent)
                .count(),
            1
        );
    }

    #[test]
    fn every_fmi3_float64_declares_the_unit_of_its_table_row() {
        for kind in ModelKind::ALL {
            let t = table_of(kind);
            let el = parse(&fmi3_of(kind));
            let vars: Vec<&Element> = el
                .iter()
                .filter(|e| e.path.last().map(String::as_str) == Some("ModelVariables"))
                .collect();
            for (e, v) in vars.iter().zip(t.variables()) {
                let a = with_declared_type(&el, &e.attrs);
                assert_eq!(a.get("unit").map(String::as_str), v.unit(), "{}", v.name);
                assert_eq!(
                    a.get("displayUnit").map(String::as_str),
                    v.display_unit(),
                    "{}",
                    v.name
                );
                assert_eq!(a.get("nominal").map(|x| f(x)), v.nominal(), "{}", v.name);
            }
            // every type defined is used
            for ty in el.iter().filter(|e| e.name == "Float64Type") {
                assert!(
                    vars.iter()
                        .any(|v| v.attrs.get("declaredType") == Some(&ty.attrs["name"])),
                    "{kind:?}: {} unused",
                    ty.attrs["name"]
                );
            }
        }
    }

    #[test]
    fn xml_is_deterministic() {
        assert_eq!(fmi2(), fmi2());
        assert_eq!(fmi3(), fmi3());
    }
}
