//! The unknowns of the fit: each a scalar of the rig's model, in a dimensionless fit coordinate
//! `z = (value - nominal) / scale` (log-scaled for EA and B), so that every coordinate's prior range
//! is about 1 and the least-squares problem is well scaled.

use super::error::CalibrationError;
use super::rig::RigParams;
use crate::analysis::sensitivity::tangent_basis;
use crate::geometry::layout::Point;
use crate::{Layout, Vec3};

/// One unknown of the calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unknown {
    /// A tendon point moved on the sphere along one of the two tangents of its nominal position
    /// ([`tangent_basis`]: `axis` 0 = e1, 1 = e2), m. Tendons from 0.
    Point {
        /// Tendon (from 0).
        tendon: usize,
        /// Origin (in F) or insertion (in M).
        point: Point,
        /// 0 = e1, 1 = e2.
        axis: usize,
    },
    /// The zero offset h0_n of actuator `tendon` (from 0), m.
    Offset {
        /// Tendon (from 0).
        tendon: usize,
    },
    /// The tendons' axial stiffness EA (one value for all), N, fitted as `ln(EA / EA_nominal)`.
    Stiffness,
    /// The viscous damping B (one factor on all three axes), fitted as `ln(B / B_nominal)`.
    Damping,
    /// Static friction coefficient mu_s (fitted as `mu_k + |z|`, so that `mu_s >= mu_k`).
    StaticFriction,
    /// Kinetic friction coefficient mu_k (fitted as `|z|`).
    KineticFriction,
    /// One component (0 = x, 1 = y, 2 = z, in M) of the link's gravity moment `m c` (kg.m): the
    /// mass stays, the centre of mass moves.
    GravityMoment {
        /// 0, 1, 2.
        axis: usize,
    },
}

/// Prior ranges (the scale of each fit coordinate).
const POINT_SCALE: f64 = 1e-3;
const OFFSET_SCALE: f64 = 5e-4;
const LOG_SCALE: f64 = 0.5;
const FRICTION_SCALE: f64 = 0.3;
const GRAVITY_MOMENT_SCALE: f64 = 2e-4;

impl Unknown {
    /// Every unknown this module knows for `n` tendons, in report order; the friction
    /// coefficients only when `friction`.
    pub fn all(n: usize, friction: bool) -> Vec<Unknown> {
        let mut v = Vec::new();
        for point in [Point::Origin, Point::Insertion] {
            for tendon in 0..n {
                for axis in 0..2 {
                    v.push(Unknown::Point {
                        tendon,
                        point,
                        axis,
                    });
                }
            }
        }
        v.extend((0..n).map(|tendon| Unknown::Offset { tendon }));
        v.push(Unknown::Stiffness);
        v.push(Unknown::Damping);
        if friction {
            v.push(Unknown::StaticFriction);
            v.push(Unknown::KineticFriction);
        }
        v.extend((0..3).map(|axis| Unknown::GravityMoment { axis }));
        v
    }

    /// A short name: `O1.e1`, `I3.e2`, `h0_2`, `EA`, `B`, `mu_s`, `mu_k`, `mc_x` (tendons from 1).
    pub fn name(&self) -> String {
        match *self {
            Unknown::Point {
                tendon,
                point,
                axis,
            } => format!("{}{}.e{}", point.letter(), tendon + 1, axis + 1),
            Unknown::Offset { tendon } => format!("h0_{}", tendon + 1),
            Unknown::Stiffness => "EA".into(),
            Unknown::Damping => "B".into(),
            Unknown::StaticFriction => "mu_s".into(),
            Unknown::KineticFriction => "mu_k".into(),
            Unknown::GravityMoment { axis } => format!("mc_{}", ["x", "y", "z"][axis]),
        }
    }

    /// What it is, in words (for the identifiability report).
    pub fn words(&self) -> String {
        match *self {
            Unknown::Point {
                tendon,
                point,
                axis,
            } => format!(
                "the {} of tendon {} along its tangent e{}",
                point.word(),
                tendon + 1,
                axis + 1
            ),
            Unknown::Offset { tendon } => format!("the zero offset of actuator {}", tendon + 1),
            Unknown::Stiffness => "the tendon stiffness EA".into(),
            Unknown::Damping => "the damping B".into(),
            Unknown::StaticFriction => "static friction".into(),
            Unknown::KineticFriction => "kinetic friction".into(),
            Unknown::GravityMoment { axis } => {
                format!(
                    "the link's gravity moment m c along {}",
                    ["x", "y", "z"][axis]
                )
            }
        }
    }

    /// The unit of [`Unknown::value`].
    pub fn unit(&self) -> &'static str {
        match self {
            Unknown::Point { .. } | Unknown::Offset { .. } => "m",
            Unknown::Stiffness => "N",
            Unknown::Damping => "N.m.s/rad",
            Unknown::StaticFriction | Unknown::KineticFriction => "1",
            Unknown::GravityMoment { .. } => "kg.m",
        }
    }

    /// The scale of the fit coordinate (its prior range), in the coordinate's own unit.
    pub fn scale(&self) -> f64 {
        match self {
            Unknown::Point { .. } => POINT_SCALE,
            Unknown::Offset { .. } => OFFSET_SCALE,
            Unknown::Stiffness | Unknown::Damping => LOG_SCALE,
            Unknown::StaticFriction | Unknown::KineticFriction => FRICTION_SCALE,
            Unknown::GravityMoment { .. } => GRAVITY_MOMENT_SCALE,
        }
    }

    /// The unknown's value in `rig` (points: the displacement from `nominal` along the tangent, m;
    /// B: of the x axis).
    pub fn value(&self, rig: &RigParams, nominal: &RigParams) -> f64 {
        let p = &rig.params;
        match *self {
            Unknown::Point {
                tendon,
                point,
                axis,
            } => {
                let (a, b) = (
                    points(&nominal.params.layout, point)[tendon],
                    points(&p.layout, point)[tendon],
                );
                let (e1, e2) = tangent_basis(&a);
                (b - a).dot(if axis == 0 { &e1 } else { &e2 })
            }
            Unknown::Offset { tendon } => rig.params.actuator_offset(tendon),
            Unknown::Stiffness => p.ea,
            Unknown::Damping => p.damping.x,
            Unknown::StaticFriction => p.friction.mu_static,
            Unknown::KineticFriction => p.friction.mu_kinetic,
            Unknown::GravityMoment { axis } => p.link_mass * p.com[axis],
        }
    }

    /// Whether `--fix name` keeps this unknown at its nominal value: `points`, `offsets`,
    /// `friction`, `mc`, or its own name.
    pub fn fixed_by(&self, name: &str) -> bool {
        match name {
            "points" => matches!(self, Unknown::Point { .. }),
            "offsets" => matches!(self, Unknown::Offset { .. }),
            "friction" => matches!(self, Unknown::StaticFriction | Unknown::KineticFriction),
            "mc" => matches!(self, Unknown::GravityMoment { .. }),
            other => self.name() == other,
        }
    }

    /// d(value)/dz at `z` (for standard errors in the value's unit).
    pub fn dvalue_dz(&self, z: f64, nominal: &RigParams) -> f64 {
        let p = &nominal.params;
        match self {
            Unknown::Stiffness => p.ea * LOG_SCALE * (z * LOG_SCALE).exp(),
            Unknown::Damping => p.damping.x * LOG_SCALE * (z * LOG_SCALE).exp(),
            Unknown::StaticFriction | Unknown::KineticFriction => FRICTION_SCALE * z.signum(),
            other => other.scale(),
        }
    }

    /// The fit coordinate of `rig`'s value (the inverse of [`apply`] for this unknown).
    pub fn z_of(&self, rig: &RigParams, nominal: &RigParams) -> f64 {
        let v = self.value(rig, nominal);
        let p = &nominal.params;
        match self {
            Unknown::Stiffness => (v / p.ea).ln() / LOG_SCALE,
            Unknown::Damping => (v / p.damping.x).ln() / LOG_SCALE,
            Unknown::StaticFriction => (v - rig.params.friction.mu_kinetic) / FRICTION_SCALE,
            Unknown::KineticFriction => v / FRICTION_SCALE,
            Unknown::Point { .. } => v / POINT_SCALE,
            Unknown::Offset { tendon } => {
                (v - nominal.params.actuator_offset(*tendon)) / OFFSET_SCALE
            }
            Unknown::GravityMoment { axis } => {
                (v - p.link_mass * p.com[*axis]) / GRAVITY_MOMENT_SCALE
            }
        }
    }
}

fn points(layout: &Layout, point: Point) -> &[Vec3] {
    match point {
        Point::Origin => layout.origins(),
        Point::Insertion => layout.insertions(),
    }
}

/// `nominal` with the unknowns set to the fit coordinates `z` (one per unknown).
pub fn apply(
    nominal: &RigParams,
    unknowns: &[Unknown],
    z: &[f64],
) -> Result<RigParams, CalibrationError> {
    let mut rig = nominal.clone();
    let p = &mut rig.params;
    let r = p.layout.radius();
    let mut origins = p.layout.origins().to_vec();
    let mut insertions = p.layout.insertions().to_vec();
    let mut moved = false;
    let (mut mu_s, mut mu_k) = (None, None);
    for (u, &z) in unknowns.iter().zip(z) {
        match *u {
            Unknown::Point {
                tendon,
                point,
                axis,
            } => {
                let nominal_point = points(&nominal.params.layout, point)[tendon];
                let (e1, e2) = tangent_basis(&nominal_point);
                let target = match point {
                    Point::Origin => &mut origins[tendon],
                    Point::Insertion => &mut insertions[tendon],
                };
                *target += if axis == 0 { e1 } else { e2 } * (z * POINT_SCALE);
                moved = true;
            }
            Unknown::Offset { tendon } => {
                if p.actuator_offsets.is_empty() {
                    p.actuator_offsets = vec![0.0; p.layout.len()];
                }
                p.actuator_offsets[tendon] =
                    nominal.params.actuator_offset(tendon) + z * OFFSET_SCALE
            }
            Unknown::Stiffness => p.ea = nominal.params.ea * (z * LOG_SCALE).exp(),
            Unknown::Damping => p.damping = nominal.params.damping * (z * LOG_SCALE).exp(),
            Unknown::StaticFriction => mu_s = Some((z * FRICTION_SCALE).abs()),
            Unknown::KineticFriction => mu_k = Some((z * FRICTION_SCALE).abs()),
            Unknown::GravityMoment { axis } => {
                if p.link_mass <= 0.0 {
                    return Err(CalibrationError::option(
                        "m_link",
                        "the gravity moment m c is fitted through c: the link mass must be > 0",
                    ));
                }
                p.com[axis] = nominal.params.com[axis] + z * GRAVITY_MOMENT_SCALE / p.link_mass;
            }
        }
    }
    if let Some(k) = mu_k {
        p.friction.mu_kinetic = k;
    }
    if let Some(s) = mu_s {
        p.friction.mu_static = p.friction.mu_kinetic + s;
    }
    if moved {
        let project = |v: &mut Vec<Vec3>| v.iter_mut().for_each(|x| *x = x.normalize() * r);
        project(&mut origins);
        project(&mut insertions);
        p.layout = Layout::new(r, origins, insertions).map_err(crate::ModelError::from)?;
    }
    Ok(rig)
}
