//! One model variable as modelDescription.xml declares it, and the attribute enums it is made of.

use crate::units::FloatType;

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

/// FMI variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    Fixed,
    Discrete,
    Continuous,
}

impl Variability {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// FMI `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Calculated,
}

impl Initial {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Calculated => "calculated",
        }
    }
}

/// The variable's type: FMI 2.0 `Real` / FMI 3.0 `Float64`, `Boolean`, or `String`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Real,
    Boolean,
    String,
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    Real(f64),
    Boolean(bool),
    String(&'static str),
}

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    /// `None`: not written (inputs and the independent variable).
    pub initial: Option<Initial>,
    pub var_type: VarType,
    /// Unit, display unit and nominal of a Real variable; `None`: it has no unit.
    pub declared_type: Option<FloatType>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub start: Option<Start>,
    pub description: String,
    /// For a state derivative: the value reference of its state.
    pub derivative_of: Option<u32>,
    /// ModelStructure dependencies (value references of inputs and states) for outputs,
    /// derivatives and event indicators; `None` for other variables.
    pub dependencies: Option<Vec<u32>>,
    /// InitialUnknowns dependencies (value references of parameters and inputs) for variables
    /// that are initial unknowns; `None` for other variables.
    pub initial_dependencies: Option<Vec<u32>>,
}

impl Variable {
    /// The start value as f64 (Booleans: 0 / 1), if any.
    pub fn start_f64(&self) -> Option<f64> {
        match self.start {
            Some(Start::Real(v)) => Some(v),
            Some(Start::Boolean(b)) => Some(if b { 1.0 } else { 0.0 }),
            Some(Start::String(_)) | None => None,
        }
    }

    /// The unit, if the variable has one.
    pub fn unit(&self) -> Option<&'static str> {
        self.declared_type.map(|t| t.unit)
    }

    /// The display unit, if the variable has one.
    pub fn display_unit(&self) -> Option<&'static str> {
        self.declared_type.and_then(|t| t.display_unit)
    }

    /// The nominal value, if the variable has one.
    pub fn nominal(&self) -> Option<f64> {
        self.declared_type.and_then(|t| t.nominal)
    }
}
