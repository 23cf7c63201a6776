//! A model's variable table: one [`Row`] a variable, each with the model's own [`Role`] for it.
//!
//! [`Table`] is what the FMU declares (the variables, as the XML writers and the documentation
//! need them); [`Roles`] adds what each variable means to the model's runtime.

use crate::kind::ModelKind;
use crate::token::content_token;
use crate::units::FloatType;
use crate::variable::{Causality, Initial, Start, VarType, Variability, Variable};

/// What a variable means to its model's runtime; each model has its own enum of them.
pub trait Role: Copy + Eq + std::fmt::Debug + Send + Sync + 'static {
    /// The model's table: every variable with its role.
    fn roles() -> &'static Roles<Self>;

    /// The role as the guid / instantiationToken hash reads it (see [`crate::token`]); `name` is
    /// the variable's.
    fn hash_key(&self, name: &str) -> String {
        let _ = name;
        format!("{self:?}")
    }
}

/// One variable of a table and its role, built as `Row::input("h1", 1, Role::H(0)).ty(..)...`.
#[derive(Debug, Clone)]
pub struct Row<R> {
    var: Variable,
    role: R,
}

impl<R: Role> Row<R> {
    fn new(
        name: impl Into<String>,
        value_reference: u32,
        role: R,
        causality: Causality,
        start: Option<Start>,
    ) -> Row<R> {
        let (variability, initial) = match causality {
            Causality::Parameter => (Variability::Fixed, Some(Initial::Exact)),
            Causality::Input | Causality::Independent => (Variability::Continuous, None),
            Causality::Output | Causality::Local => {
                (Variability::Continuous, Some(Initial::Calculated))
            }
        };
        let var_type = match start {
            Some(Start::Boolean(_)) => VarType::Boolean,
            Some(Start::String(_)) => VarType::String,
            _ => VarType::Real,
        };
        Row {
            var: Variable {
                name: name.into(),
                value_reference,
                causality,
                variability,
                initial,
                var_type,
                declared_type: None,
                min: None,
                max: None,
                start,
                description: String::new(),
                derivative_of: None,
                dependencies: None,
                initial_dependencies: None,
            },
            role,
        }
    }

    /// The independent variable.
    pub fn independent(name: impl Into<String>, value_reference: u32, role: R) -> Row<R> {
        Row::new(name, value_reference, role, Causality::Independent, None)
    }

    /// A Real input with its start value.
    pub fn input(name: impl Into<String>, value_reference: u32, role: R, start: f64) -> Row<R> {
        let start = Some(Start::Real(start));
        Row::new(name, value_reference, role, Causality::Input, start)
    }

    /// A Real output (calculated).
    pub fn output(name: impl Into<String>, value_reference: u32, role: R) -> Row<R> {
        Row::new(name, value_reference, role, Causality::Output, None)
    }

    /// A Real local variable (calculated).
    pub fn local(name: impl Into<String>, value_reference: u32, role: R) -> Row<R> {
        Row::new(name, value_reference, role, Causality::Local, None)
    }

    /// A fixed Real parameter with its start value.
    pub fn parameter(name: impl Into<String>, value_reference: u32, role: R, start: f64) -> Row<R> {
        let start = Some(Start::Real(start));
        Row::new(name, value_reference, role, Causality::Parameter, start)
    }

    /// A fixed Boolean parameter.
    pub fn flag(name: impl Into<String>, value_reference: u32, role: R, start: bool) -> Row<R> {
        let start = Some(Start::Boolean(start));
        Row::new(name, value_reference, role, Causality::Parameter, start)
    }

    /// A fixed String parameter.
    pub fn text(
        name: impl Into<String>,
        value_reference: u32,
        role: R,
        start: &'static str,
    ) -> Row<R> {
        let start = Some(Start::String(start));
        Row::new(name, value_reference, role, Causality::Parameter, start)
    }

    /// Its unit, display unit and nominal.
    pub fn ty(mut self, t: FloatType) -> Row<R> {
        self.var.declared_type = Some(t);
        self
    }

    /// Its unit, display unit and nominal, if any.
    pub fn ty_opt(mut self, t: Option<FloatType>) -> Row<R> {
        self.var.declared_type = t;
        self
    }

    pub fn min(mut self, min: f64) -> Row<R> {
        self.var.min = Some(min);
        self
    }

    pub fn min_opt(mut self, min: Option<f64>) -> Row<R> {
        self.var.min = min;
        self
    }

    pub fn max(mut self, max: f64) -> Row<R> {
        self.var.max = Some(max);
        self
    }

    /// The description attribute.
    pub fn doc(mut self, description: impl Into<String>) -> Row<R> {
        self.var.description = description.into();
        self
    }

    /// A state derivative: the value reference of its state.
    pub fn derivative_of(mut self, state: u32) -> Row<R> {
        self.var.derivative_of = Some(state);
        self
    }

    /// Changes only at communication points.
    pub fn discrete(mut self) -> Row<R> {
        self.var.variability = Variability::Discrete;
        self
    }

    /// A Boolean output (the type of a calculated variable does not follow from a start value).
    pub fn boolean(mut self) -> Row<R> {
        self.var.var_type = VarType::Boolean;
        self
    }
}

/// The rows of a table under construction.
#[derive(Debug, Clone)]
pub struct Rows<R> {
    vars: Vec<Variable>,
    roles: Vec<R>,
}

impl<R: Role> Default for Rows<R> {
    fn default() -> Self {
        Rows {
            vars: Vec::new(),
            roles: Vec::new(),
        }
    }
}

impl<R: Role> Rows<R> {
    pub fn push(&mut self, row: Row<R>) {
        self.vars.push(row.var);
        self.roles.push(row.role);
    }

    /// The variables so far with their roles.
    pub fn iter(&self) -> impl Iterator<Item = (&Variable, R)> + '_ {
        self.vars.iter().zip(self.roles.iter().copied())
    }

    /// Value references of the variables whose role satisfies `f`, in table order.
    pub fn vrs(&self, f: impl Fn(R) -> bool) -> Vec<u32> {
        self.vrs_where(|_, r| f(r))
    }

    /// Value references of the variables that satisfy `f`, in table order.
    pub fn vrs_where(&self, f: impl Fn(&Variable, R) -> bool) -> Vec<u32> {
        self.iter()
            .filter(|(v, r)| f(v, *r))
            .map(|(v, _)| v.value_reference)
            .collect()
    }

    /// Set the ModelStructure dependencies of every variable: `f` gives (dependencies, initial
    /// dependencies).
    #[allow(clippy::type_complexity)]
    pub fn set_dependencies(
        &mut self,
        f: impl Fn(&Variable, R) -> (Option<Vec<u32>>, Option<Vec<u32>>),
    ) {
        for (v, &r) in self.vars.iter_mut().zip(&self.roles) {
            let deps = f(v, r);
            (v.dependencies, v.initial_dependencies) = deps;
        }
    }

    /// The finished table: indexed by value reference, with its guid. `event_indicators`: value
    /// references of the event indicators of model exchange, in order.
    pub fn finish(self, kind: ModelKind, event_indicators: Vec<u32>) -> Roles<R> {
        let mut by_vr = Vec::new();
        for (i, v) in self.vars.iter().enumerate() {
            let k = v.value_reference as usize;
            if by_vr.len() <= k {
                by_vr.resize(k + 1, None);
            }
            assert!(by_vr[k].is_none(), "duplicate value reference {k}");
            by_vr[k] = Some(i);
        }
        let keys: Vec<String> = self
            .vars
            .iter()
            .zip(&self.roles)
            .map(|(v, r)| r.hash_key(&v.name))
            .collect();
        let token = content_token(kind, &self.vars, &keys);
        Roles {
            table: Table {
                kind,
                vars: self.vars,
                by_vr,
                token,
                event_indicators,
            },
            roles: self.roles,
        }
    }
}

/// The variable table with its index by value reference and its content hash.
#[derive(Debug, Clone)]
pub struct Table {
    kind: ModelKind,
    vars: Vec<Variable>,
    by_vr: Vec<Option<usize>>,
    token: String,
    event_indicators: Vec<u32>,
}

impl Table {
    /// Which model this is the table of.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// All variables, in modelDescription order.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// Position of the variable with this value reference in [`Table::variables`].
    pub fn index_of(&self, value_reference: u32) -> Option<usize> {
        self.by_vr.get(value_reference as usize).copied().flatten()
    }

    /// The variable with this value reference.
    pub fn by_vr(&self, value_reference: u32) -> Option<&Variable> {
        self.index_of(value_reference).map(|i| &self.vars[i])
    }

    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.vars.iter().find(|v| v.name == name)
    }

    /// The guid (FMI 2.0) / instantiationToken (FMI 3.0): `{8-4-4-4-12}` hex digits of a 128-bit
    /// hash of the table's content.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// The state derivatives in order (value references).
    pub fn derivative_vrs(&self) -> Vec<u32> {
        self.vars
            .iter()
            .filter(|v| v.derivative_of.is_some())
            .map(|v| v.value_reference)
            .collect()
    }

    /// The continuous states in the order of their derivatives (value references).
    pub fn state_vrs(&self) -> Vec<u32> {
        self.vars.iter().filter_map(|v| v.derivative_of).collect()
    }

    /// The event indicators in order (value references).
    pub fn event_indicator_vrs(&self) -> &[u32] {
        &self.event_indicators
    }
}

/// A table and the role of each of its variables.
#[derive(Debug, Clone)]
pub struct Roles<R> {
    table: Table,
    roles: Vec<R>,
}

impl<R: Role> Roles<R> {
    /// The variables.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// The role of variable `index` of [`Table::variables`].
    pub fn role(&self, index: usize) -> R {
        self.roles[index]
    }

    /// The index of the variable with this role (panics if there is none: a table bug).
    pub fn index(&self, role: R) -> usize {
        self.roles
            .iter()
            .position(|&r| r == role)
            .unwrap_or_else(|| panic!("no variable with role {role:?}"))
    }

    /// The variable with this role (panics if there is none: a table bug).
    pub fn variable(&self, role: R) -> &Variable {
        &self.table.vars[self.index(role)]
    }

    /// The value reference of the variable with this role (panics if there is none).
    pub fn vr(&self, role: R) -> u32 {
        self.variable(role).value_reference
    }
}
