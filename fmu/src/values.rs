//! The value store of an instance: the current value of every parameter and input (and the start
//! values of the rest), by position in the model's table.

use crate::error::{FmuError, FmuResult};
use modeldescription::{Causality, Role, Roles, Start, Table, VarType, Variable};

/// The values of one instance.
#[derive(Clone)]
pub struct Values<R: 'static> {
    roles: &'static Roles<R>,
    /// By table index (Booleans as 0.0 / 1.0); outputs and locals keep their (unused) start.
    reals: Vec<f64>,
    /// String parameters by table index (empty for other variables).
    strings: Vec<String>,
}

/// A variable of a get or set call, found by its value reference.
#[derive(Debug, Clone, Copy)]
pub struct Found<R> {
    /// Its position in the table (and the value store).
    pub index: usize,
    pub role: R,
    pub var: &'static Variable,
}

impl<R: Role> Values<R> {
    /// The start values of the table.
    pub fn new(roles: &'static Roles<R>) -> Values<R> {
        let vars = roles.table().variables();
        Values {
            roles,
            reals: vars.iter().map(|v| v.start_f64().unwrap_or(0.0)).collect(),
            strings: vars
                .iter()
                .map(|v| match v.start {
                    Some(Start::String(s)) => s.to_string(),
                    _ => String::new(),
                })
                .collect(),
        }
    }

    pub fn roles(&self) -> &'static Roles<R> {
        self.roles
    }

    pub fn table(&self) -> &'static Table {
        self.roles.table()
    }

    /// The identifier of the model.
    pub fn model(&self) -> &'static str {
        self.table().kind().identifier()
    }

    /// The value of variable `index` (Booleans 0 / 1).
    pub fn real(&self, index: usize) -> f64 {
        self.reals[index]
    }

    /// The value of the variable with this role.
    pub fn of(&self, role: R) -> f64 {
        self.reals[self.roles.index(role)]
    }

    /// The string value of variable `index`.
    pub fn string(&self, index: usize) -> &str {
        &self.strings[index]
    }

    /// The string value of the variable with this role.
    pub fn string_of(&self, role: R) -> &str {
        &self.strings[self.roles.index(role)]
    }

    pub(crate) fn set_real(&mut self, index: usize, x: f64) {
        self.reals[index] = x;
    }

    pub(crate) fn set_string(&mut self, index: usize, s: String) {
        self.strings[index] = s;
    }

    /// The variable with value reference `vr`, refused unless it is of type `ty`.
    pub fn lookup(&self, vr: u32, ty: VarType) -> FmuResult<Found<R>> {
        let t = self.table();
        let index = t.index_of(vr).ok_or(FmuError::UnknownVariable {
            vr,
            model: self.model(),
        })?;
        let var = &t.variables()[index];
        if var.var_type != ty {
            return Err(FmuError::WrongType {
                name: var.name.clone(),
                vr,
                is: var.var_type,
                not: ty,
            });
        }
        Ok(Found {
            index,
            role: self.roles.role(index),
            var,
        })
    }

    /// The variables of `vrs`, one by one, each refused unless it is of type `ty`.
    pub fn found<'a>(&'a self, vrs: &'a [u32], ty: VarType) -> Lookup<'a, R> {
        Lookup {
            values: self,
            vrs: vrs.iter(),
            ty,
        }
    }

    /// The table positions of the String parameters, whose text an FMU state holds (since
    /// format version 3).
    pub fn settable_strings(&self) -> impl Iterator<Item = usize> + '_ {
        let vars = self.table().variables();
        self.settable()
            .filter(move |&i| vars[i].var_type == VarType::String)
    }

    /// The table positions of the parameters and inputs, the values an FMU state holds.
    pub fn settable(&self) -> impl Iterator<Item = usize> + '_ {
        self.table()
            .variables()
            .iter()
            .enumerate()
            .filter(|(_, v)| matches!(v.causality, Causality::Parameter | Causality::Input))
            .map(|(i, _)| i)
    }
}

/// The variables of a get call, looked up in turn (an unknown one fails when it is reached).
pub struct Lookup<'a, R: 'static> {
    values: &'a Values<R>,
    vrs: std::slice::Iter<'a, u32>,
    ty: VarType,
}

impl<R: Role> Iterator for Lookup<'_, R> {
    type Item = FmuResult<Found<R>>;

    fn next(&mut self) -> Option<Self::Item> {
        self.vrs.next().map(|&vr| self.values.lookup(vr, self.ty))
    }
}
