//! The guid / instantiationToken: a hash of a table's content.
//!
//! The hash reads each variable in one fixed text form, the `Debug` form of the [`Variable`]
//! struct below (field names and order as they were when the FMUs were first released, the role
//! as [`crate::Role::hash_key`] writes it), then the unit definitions. The form is frozen so that
//! an unchanged table keeps the token of the released FMUs: the FMU-state format stores a hash of
//! the token, so saved states stay readable.

use crate::kind::ModelKind;
use crate::kind::N_TENDONS;
use crate::units::UNITS;
use crate::variable::{Causality, Initial, Start, VarType, Variability};

/// FNV-1a, 64 bit, with a given offset basis.
pub fn fnv1a64(basis: u64, bytes: &[u8]) -> u64 {
    let mut h = basis;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The standard FNV-1a 64-bit offset basis.
pub const FNV64_BASIS: u64 = 0xcbf2_9ce4_8422_2325;

/// A role key, written verbatim by `Debug`.
struct Key<'a>(&'a str);

impl std::fmt::Debug for Key<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

/// The text form of one variable (see the module documentation): do not rename or reorder.
#[derive(Debug)]
#[allow(dead_code)] // its fields are read by Debug only
struct Variable<'a> {
    name: &'a str,
    value_reference: u32,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
    var_type: VarType,
    unit: Option<&'static str>,
    display_unit: Option<&'static str>,
    min: Option<f64>,
    max: Option<f64>,
    nominal: Option<f64>,
    start: Option<Start>,
    description: &'a str,
    role: Key<'a>,
    derivative_of: Option<u32>,
    dependencies: &'a Option<Vec<u32>>,
    initial_dependencies: &'a Option<Vec<u32>>,
}

/// The token of a table: its variables with their role keys.
pub(crate) fn content_token(
    kind: ModelKind,
    vars: &[crate::variable::Variable],
    role_keys: &[String],
) -> String {
    let mut content = format!("{};N={N_TENDONS};", kind.identifier());
    for (v, key) in vars.iter().zip(role_keys) {
        let hashed = Variable {
            name: &v.name,
            value_reference: v.value_reference,
            causality: v.causality,
            variability: v.variability,
            initial: v.initial,
            var_type: v.var_type,
            unit: v.unit(),
            display_unit: v.display_unit(),
            min: v.min,
            max: v.max,
            nominal: v.nominal(),
            start: v.start,
            description: &v.description,
            role: Key(key),
            derivative_of: v.derivative_of,
            dependencies: &v.dependencies,
            initial_dependencies: &v.initial_dependencies,
        };
        // Debug of f64 is the shortest round-trip form: deterministic.
        content.push_str(&format!("{hashed:?};"));
    }
    for u in UNITS {
        content.push_str(&format!("{u:?};"));
    }
    let a = fnv1a64(FNV64_BASIS, content.as_bytes());
    let b = fnv1a64(FNV64_BASIS ^ 0x9e37_79b9_7f4a_7c15, content.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{table, table_of, Role as _};

    #[test]
    fn token_is_stable_and_well_formed() {
        let t = table();
        let roles = crate::plant::roles();
        let keys: Vec<String> = t
            .variables()
            .iter()
            .enumerate()
            .map(|(i, v)| roles.role(i).hash_key(&v.name))
            .collect();
        let again = content_token(ModelKind::Plant, t.variables(), &keys);
        assert_eq!(t.token(), again);
        assert_eq!(t.token().len(), 38);
        let mut changed = t.variables().to_vec();
        changed[1].start = Some(Start::Real(1.0));
        assert_ne!(content_token(ModelKind::Plant, &changed, &keys), t.token());
    }

    #[test]
    fn the_tokens_are_those_of_the_released_fmus() {
        let released = [
            // the plant's changed with its actuator offsets h0_1..h0_4 (vr 165..168), then with
            // zenoh_protocol and ros_namespace (vr 176, 177), then with the tracker's
            // registration reg_base_x..reg_marker_z (vr 180..185)
            (ModelKind::Plant, "{bfe4677a-c860-7359-6753-be3326a09e1a}"),
            (
                ModelKind::Controller,
                "{c296ec92-e8c7-bdd3-b06c-068b5574d1e6}",
            ),
            (ModelKind::Servo, "{b4becb1e-55c9-c405-69f9-a968c4fc304c}"),
            (ModelKind::Tracker, "{4314f321-555d-87e6-4cd7-b2fd66cfb003}"),
        ];
        for (kind, token) in released {
            assert_eq!(table_of(kind).token(), token, "{kind:?}");
        }
    }
}
