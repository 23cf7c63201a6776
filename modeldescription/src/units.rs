//! The units of the tables and the Float64 types that carry them.
//!
//! A variable names its type ([`FloatType`]: unit, display unit, nominal). FMI 2.0 writes the three
//! attributes on each `Real`; FMI 3.0 declares each type once in `TypeDefinitions` and a variable
//! refers to it by `declaredType`, as the Reference FMUs do. FMI 3.0 would also take the attributes
//! on the `Float64` element itself, but importers built on fmi-schema (the `fmi` crate) read them
//! only on a type definition.

/// A unit definition: name, SI base-unit exponents, display units (name, factor).
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: &'static str,
    /// (base unit attribute, exponent), e.g. ("kg", 1), ("m", 2), ("s", -2).
    pub base: &'static [(&'static str, i32)],
    /// (name, factor): display value = factor * value.
    pub display: &'static [(&'static str, f64)],
}

/// Degrees per radian, the factor of the display unit `deg`.
pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// The units used by the tables.
pub const UNITS: &[Unit] = &[
    Unit {
        name: "s",
        base: &[("s", 1)],
        display: &[],
    },
    Unit {
        name: "m",
        base: &[("m", 1)],
        display: &[("mm", 1000.0)],
    },
    Unit {
        name: "rad",
        base: &[("rad", 1)],
        display: &[("deg", DEG_PER_RAD)],
    },
    Unit {
        name: "rad/s",
        base: &[("s", -1), ("rad", 1)],
        display: &[("deg/s", DEG_PER_RAD)],
    },
    Unit {
        name: "1",
        base: &[],
        display: &[],
    },
    Unit {
        name: "N",
        base: &[("kg", 1), ("m", 1), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "N.m",
        base: &[("kg", 1), ("m", 2), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "N.m.s/rad",
        base: &[("kg", 1), ("m", 2), ("s", -1), ("rad", -1)],
        display: &[],
    },
    Unit {
        name: "kg",
        base: &[("kg", 1)],
        display: &[],
    },
    Unit {
        name: "kg.m2",
        base: &[("kg", 1), ("m", 2)],
        display: &[],
    },
    Unit {
        name: "m/s2",
        base: &[("m", 1), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "1/s",
        base: &[("s", -1)],
        display: &[],
    },
    Unit {
        name: "rad/s2",
        base: &[("s", -2), ("rad", 1)],
        display: &[],
    },
];

/// A Float64 type: the unit of a Real variable, the unit it is shown in, and its nominal value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatType {
    /// The `name` of its FMI 3.0 `Float64Type` (a variable's `declaredType`).
    pub name: &'static str,
    /// One of [`UNITS`].
    pub unit: &'static str,
    /// One of the unit's display units.
    pub display_unit: Option<&'static str>,
    pub nominal: Option<f64>,
}

const fn unit(name: &'static str, unit: &'static str) -> FloatType {
    FloatType {
        name,
        unit,
        display_unit: None,
        nominal: None,
    }
}

const fn shown(name: &'static str, unit: &'static str, display: &'static str) -> FloatType {
    FloatType {
        name,
        unit,
        display_unit: Some(display),
        nominal: None,
    }
}

/// The types, one per combination of unit, display unit and nominal the tables use.
pub mod ty {
    use super::{shown, unit, FloatType};

    pub const TIME: FloatType = unit("Time", "s");
    pub const ANGLE: FloatType = shown("Angle", "rad", "deg");
    pub const ANGULAR_VELOCITY: FloatType = shown("AngularVelocity", "rad/s", "deg/s");
    /// omega as a continuous state of model exchange, of order 1 rad/s.
    pub const ANGULAR_VELOCITY_STATE: FloatType = FloatType {
        nominal: Some(1.0),
        ..shown("AngularVelocityState", "rad/s", "deg/s")
    };
    pub const ANGULAR_ACCELERATION: FloatType = unit("AngularAcceleration", "rad/s2");
    pub const DIMENSIONLESS: FloatType = unit("Dimensionless", "1");
    /// A quaternion component as a continuous state of model exchange, of order 1.
    pub const QUATERNION_STATE: FloatType = FloatType {
        nominal: Some(1.0),
        ..unit("QuaternionState", "1")
    };
    pub const RATE: FloatType = unit("Rate", "1/s");
    pub const LENGTH: FloatType = shown("Length", "m", "mm");
    /// An actuator position h_n, of order 1 mm.
    pub const ACTUATOR_POSITION: FloatType = FloatType {
        nominal: Some(1e-3),
        ..shown("ActuatorPosition", "m", "mm")
    };
    /// The tracker's marker geometry, shown in m.
    pub const MARKER_LENGTH: FloatType = unit("MarkerLength", "m");
    pub const FORCE: FloatType = unit("Force", "N");
    pub const TORQUE: FloatType = unit("Torque", "N.m");
    pub const ROTATIONAL_DAMPING: FloatType = unit("RotationalDamping", "N.m.s/rad");
    pub const MASS: FloatType = unit("Mass", "kg");
    pub const MOMENT_OF_INERTIA: FloatType = unit("MomentOfInertia", "kg.m2");
    pub const ACCELERATION: FloatType = unit("Acceleration", "m/s2");
}

/// Every type, in the order FMI 3.0 `TypeDefinitions` lists them.
pub const FLOAT_TYPES: &[FloatType] = &[
    ty::TIME,
    ty::ANGLE,
    ty::ANGULAR_VELOCITY,
    ty::ANGULAR_VELOCITY_STATE,
    ty::ANGULAR_ACCELERATION,
    ty::DIMENSIONLESS,
    ty::QUATERNION_STATE,
    ty::RATE,
    ty::LENGTH,
    ty::ACTUATOR_POSITION,
    ty::MARKER_LENGTH,
    ty::FORCE,
    ty::TORQUE,
    ty::ROTATIONAL_DAMPING,
    ty::MASS,
    ty::MOMENT_OF_INERTIA,
    ty::ACCELERATION,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_has_a_defined_unit_and_display_unit_and_a_unique_name() {
        for (i, t) in FLOAT_TYPES.iter().enumerate() {
            let u = UNITS
                .iter()
                .find(|u| u.name == t.unit)
                .unwrap_or_else(|| panic!("type {}: unit {} is not defined", t.name, t.unit));
            if let Some(d) = t.display_unit {
                assert!(
                    u.display.iter().any(|(n, _)| *n == d),
                    "type {}: {d} is not a display unit of {}",
                    t.name,
                    t.unit
                );
            }
            assert!(
                FLOAT_TYPES[i + 1..].iter().all(|o| o.name != t.name),
                "type name {} twice",
                t.name
            );
            assert!(
                FLOAT_TYPES[i + 1..]
                    .iter()
                    .all(|o| (o.unit, o.display_unit, o.nominal)
                        != (t.unit, t.display_unit, t.nominal)),
                "type {} declared twice under other names",
                t.name
            );
        }
    }
}
