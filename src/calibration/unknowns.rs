//! The unknowns of the fit: each a scalar of the rig's model, in a dimensionless fit coordinate
//! `z = (value - nominal) / scale` (log-scaled for EA and B), so that every coordinate's prior range
//! is about 1 and the least-squares problem is well scaled.

use super::error::CalibrationError;
use super::rig::RigParams;
use crate::analysis::sensitivity::tangent_basis;
use crate::geometry::kinematics::rest_lengths;
use crate::geometry::layout::Point;
use crate::geometry::registration::{best_rotation, Registration};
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
    /// One component (0 = x, 1 = y, 2 = z) of the rotation vector of one of the tracker's
    /// registrations ([`Registration`]), rad. Not among
    /// [`Unknown::all`]: [`Unknown::registration`] adds them, and the fit then fixes the gauge on the
    /// points instead ([`gauged`]).
    Registration {
        /// The base's (`A`, F in the tracker's base frame) or the marker's (`B`).
        frame: Tracked,
        /// 0, 1, 2.
        axis: usize,
    },
}

/// Which of the tracker's two registrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tracked {
    /// `A`: the tracker's base body against F (it co-varies with every origin).
    Base,
    /// `B`: the tracker's marker against M (it co-varies with every insertion).
    Marker,
}

impl Tracked {
    fn word(self) -> &'static str {
        match self {
            Tracked::Base => "base",
            Tracked::Marker => "marker",
        }
    }

    /// The tendon points that turn with this registration.
    pub fn points(self) -> Point {
        match self {
            Tracked::Base => Point::Origin,
            Tracked::Marker => Point::Insertion,
        }
    }
}

/// Prior ranges (the scale of each fit coordinate).
/// A point coordinate's prior range (m).
pub const POINT_SCALE: f64 = 1e-3;
const OFFSET_SCALE: f64 = 5e-4;
const LOG_SCALE: f64 = 0.5;
const FRICTION_SCALE: f64 = 0.3;
const GRAVITY_MOMENT_SCALE: f64 = 2e-4;
/// A registration component's prior range (rad, about 3 deg): a tracker registered by hand.
const REGISTRATION_SCALE: f64 = 0.05;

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

    /// The six registration components (base x, y, z, then marker x, y, z).
    pub fn registration() -> Vec<Unknown> {
        [Tracked::Base, Tracked::Marker]
            .into_iter()
            .flat_map(|frame| (0..3).map(move |axis| Unknown::Registration { frame, axis }))
            .collect()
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
            Unknown::Registration { frame, axis } => {
                format!("reg_{}_{}", frame.word(), ["x", "y", "z"][axis])
            }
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
            Unknown::Registration { frame, axis } => format!(
                "the tracker's {} registration about {}",
                frame.word(),
                ["x", "y", "z"][axis]
            ),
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
            Unknown::Registration { .. } => "rad",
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
            Unknown::Registration { .. } => REGISTRATION_SCALE,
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
            Unknown::Registration { frame, axis } => registration(&p.registration, frame)[axis],
        }
    }

    /// Whether `--fix name` keeps this unknown at its nominal value: `points`, `offsets`,
    /// `friction`, `mc`, `registration`, or its own name.
    pub fn fixed_by(&self, name: &str) -> bool {
        match name {
            "points" => matches!(self, Unknown::Point { .. }),
            "offsets" => matches!(self, Unknown::Offset { .. }),
            "friction" => matches!(self, Unknown::StaticFriction | Unknown::KineticFriction),
            "mc" => matches!(self, Unknown::GravityMoment { .. }),
            "registration" => matches!(self, Unknown::Registration { .. }),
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
            Unknown::Registration { frame, axis } => {
                (v - registration(&p.registration, *frame)[*axis]) / REGISTRATION_SCALE
            }
        }
    }
}

fn registration(reg: &Registration, frame: Tracked) -> &[f64; 3] {
    match frame {
        Tracked::Base => &reg.base,
        Tracked::Marker => &reg.marker,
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
            Unknown::Registration { frame, axis } => {
                let v = match frame {
                    Tracked::Base => &mut p.registration.base,
                    Tracked::Marker => &mut p.registration.marker,
                };
                v[axis] = registration(&nominal.params.registration, frame)[axis]
                    + z * REGISTRATION_SCALE;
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

/// The registrations whose gauge the fit fixes on the points: those among `unknowns` whose points
/// (every origin for the base, every insertion for the marker) are all free too. A rotation of
/// such a registration is otherwise the same as the opposite rotation of all its points (and of c
/// with the insertions, of gravity with the origins), so the fit holds the points' best-fit
/// rotation from their nominal positions ([`best_rotation`]) at the identity, and the
/// registration takes up the rotation. The offsets must be free as well: the rest lengths are the
/// arc lengths at home (eq. 2's `L0_n`), which the rotation changes and the offsets take up. Where
/// some of the points or offsets are fixed, they set the gauge.
pub fn gauged(unknowns: &[Unknown], n_tendons: usize) -> Vec<Tracked> {
    [Tracked::Base, Tracked::Marker]
        .into_iter()
        .filter(|&frame| {
            let reg = unknowns
                .iter()
                .any(|u| matches!(u, Unknown::Registration { frame: f, .. } if *f == frame));
            let free = unknowns
                .iter()
                .filter(|u| matches!(u, Unknown::Point { point, .. } if *point == frame.points()))
                .count();
            let offsets = unknowns
                .iter()
                .filter(|u| matches!(u, Unknown::Offset { .. }))
                .count();
            reg && free == 2 * n_tendons && offsets == n_tendons
        })
        .collect()
}

/// The rotation vector (rad) of the best-fit rotation from `nominal`'s points of `frame` to
/// `rig`'s: what the gauge of a [`gauged`] registration holds at zero.
pub fn points_rotation(rig: &RigParams, nominal: &RigParams, frame: Tracked) -> Vec3 {
    let pick = |r: &RigParams| points(&r.params.layout, frame.points()).to_vec();
    best_rotation(&pick(nominal), &pick(rig)).scaled_axis()
}

/// `truth` in the fit's gauge for `unknowns`: for each [`gauged`] registration, the same rig
/// described with its points' best-fit rotation moved into the registration. For the marker
/// (rotation `Q` of the insertions): insertions `Q^T I_n`, c `Q^T c`, inertia `Q^T J Q`, marker
/// `Q^T B`, so that the tracker sees the same `A R B` with the joint at `R Q`. For the base
/// (rotation `P` of the origins): origins and gravity `P^T`, base `A P`, the joint at `P^T R`.
/// The home pose moves with the joint, so each offset `h0_n` takes up the change of its rest
/// length `L0_n` (the stretch of eq. 2 sees `L0_n - h0_n`).
/// (The fit holds gravity and the inertia at their nominal values, so for them the symmetry is
/// not exact: the estimates of a light link are compared in this gauge.)
pub fn in_gauge(
    truth: &RigParams,
    nominal: &RigParams,
    unknowns: &[Unknown],
) -> Result<RigParams, CalibrationError> {
    let (n, nominal_n) = (truth.params.layout.len(), nominal.params.layout.len());
    if n != nominal_n {
        return Err(CalibrationError::option(
            "truth",
            format!(
                "{n} tendons, where the nominal rig has {nominal_n}: a truth is of the same rig"
            ),
        ));
    }
    let mut out = truth.clone();
    let p = &mut out.params;
    let r = p.layout.radius();
    let mut origins = p.layout.origins().to_vec();
    let mut insertions = p.layout.insertions().to_vec();
    for frame in gauged(unknowns, p.layout.len()) {
        let q = nalgebra::UnitQuaternion::from_scaled_axis(points_rotation(truth, nominal, frame));
        let qt = q.inverse();
        let reg = p.registration;
        match frame {
            Tracked::Marker => {
                insertions.iter_mut().for_each(|x| *x = qt * *x);
                p.com = qt * p.com;
                let m = *q.to_rotation_matrix().matrix();
                p.inertia = m.transpose() * p.inertia * m;
                p.registration = Registration::from_rotations(
                    &reg.base_rotation(),
                    &(qt * reg.marker_rotation()),
                );
            }
            Tracked::Base => {
                origins.iter_mut().for_each(|x| *x = qt * *x);
                p.gravity = qt * p.gravity;
                p.registration = Registration::from_rotations(
                    &(reg.base_rotation() * q),
                    &reg.marker_rotation(),
                );
            }
        }
    }
    let project = |v: &mut Vec<Vec3>| v.iter_mut().for_each(|x| *x = x.normalize() * r);
    project(&mut origins);
    project(&mut insertions);
    let layout = Layout::new(r, origins, insertions).map_err(crate::ModelError::from)?;
    let (before, after) = (rest_lengths(&p.layout), rest_lengths(&layout));
    p.actuator_offsets = (0..layout.len())
        .map(|n| p.actuator_offset(n) + after[n] - before[n])
        .collect();
    p.layout = layout;
    Ok(out)
}
