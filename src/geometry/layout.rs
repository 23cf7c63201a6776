//! The tendon layout: ball radius `r`, origins `O_n` on the socket (frame F) and insertions `I_n` on
//! the ball (frame M), validated once on construction (paper section II.A, Fig. 2).
//!
//! The checks here are geometric. Whether the tendons can hold the ball at home (force closure,
//! eq. 8) is statics: [`crate::model::Model::new`] refuses a layout without it, and so do the layout
//! files (`files` feature).

use crate::Vec3;
use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

/// Which point of a tendon an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Point {
    /// The origin `O_n`, on the socket, in F.
    Origin,
    /// The insertion `I_n`, on the ball, in M.
    Insertion,
}

impl Point {
    /// `O` or `I`.
    pub fn letter(self) -> char {
        match self {
            Point::Origin => 'O',
            Point::Insertion => 'I',
        }
    }
    /// `origin` or `insertion`.
    pub fn word(self) -> &'static str {
        match self {
            Point::Origin => "origin",
            Point::Insertion => "insertion",
        }
    }
}

/// Why a layout was refused. Tendons are numbered from 1, as in the paper and the FMU variables.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// `r <= 0` or not finite.
    #[error("ball radius r = {0} m is invalid: it must be finite and > 0")]
    Radius(f64),
    /// Fewer than 4 tendons: 3 rotational DOF need at least N = 4 for force closure (section II.C).
    #[error("a layout needs at least 4 tendons for force closure of 3 DOF; got {0}")]
    TooFewTendons(usize),
    /// Different numbers of origins and insertions.
    #[error("{origins} origins but {insertions} insertions: each tendon needs one of each")]
    CountMismatch {
        /// Number of origins given.
        origins: usize,
        /// Number of insertions given.
        insertions: usize,
    },
    /// A coordinate that is NaN or infinite.
    #[error("{}{tendon}_{axis} (the {} of tendon {tendon}) is {value}: not finite", point.letter(), point.word())]
    NotFinite {
        /// Tendon number, from 1.
        tendon: usize,
        /// Origin or insertion.
        point: Point,
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
        /// The offending value.
        value: f64,
    },
    /// A point further from the sphere than a relative 1e-9 of r.
    #[error("{}{tendon} (the {} of tendon {tendon}) is {distance} m from the centre, not on the ball of radius r = {radius} m (relative error {:.3e} > 1e-9)", point.letter(), point.word(), (distance - radius).abs() / radius)]
    OffSphere {
        /// Tendon number, from 1.
        tendon: usize,
        /// Origin or insertion.
        point: Point,
        /// `|point|` (m).
        distance: f64,
        /// `r` (m).
        radius: f64,
    },
    /// Origin, insertion and centre (nearly) collinear at home: the torque direction is undefined (section II.B).
    #[error("tendon {tendon} is singular at home: sin(phi) = {sin_phi:.3e} < 1e-6 (O{tendon}, I{tendon} and the centre are collinear; section II.B)")]
    SingularAtHome {
        /// Tendon number, from 1.
        tendon: usize,
        /// `sin(phi_n)` at home.
        sin_phi: f64,
    },
    /// No strictly positive tension set balances at home (eq. 8).
    #[error("the layout has no force closure at home: no tensions t > 0 give A t = 0 (eq. 8)")]
    NoForceClosureAtHome,
}

impl LayoutError {
    /// The FMU parameter(s) the error is about, by the contract's names (`r`, `O2`, `I3_z`, ...).
    pub fn parameter(&self) -> String {
        match self {
            LayoutError::Radius(_) => "r".into(),
            LayoutError::TooFewTendons(_) | LayoutError::CountMismatch { .. } => "N".into(),
            LayoutError::NotFinite {
                tendon,
                point,
                axis,
                ..
            } => format!("{}{tendon}_{axis}", point.letter()),
            LayoutError::OffSphere { tendon, point, .. } => format!("{}{tendon}", point.letter()),
            LayoutError::SingularAtHome { tendon, .. } => format!("O{tendon}/I{tendon}"),
            LayoutError::NoForceClosureAtHome => "O1..ON/I1..IN".into(),
        }
    }
}

/// The layout as it is written in a file: `radius` (m), `origins` and `insertions` (m, `[x, y, z]`).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LayoutFile {
    radius: f64,
    origins: Vec<[f64; 3]>,
    insertions: Vec<[f64; 3]>,
}

/// A validated tendon layout (immutable once built).
///
/// * `radius`: ball radius r (m);
/// * `origins`: `O_n` on the socket, in the fixed frame F (m), `|O_n| = r`;
/// * `insertions`: `I_n` on the ball, in the moving frame M (m), `|I_n| = r`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LayoutFile", into = "LayoutFile")]
pub struct Layout {
    radius: f64,
    origins: Vec<Vec3>,
    insertions: Vec<Vec3>,
}

impl TryFrom<LayoutFile> for Layout {
    type Error = LayoutError;
    fn try_from(f: LayoutFile) -> Result<Self, LayoutError> {
        Layout::new(
            f.radius,
            f.origins.iter().map(|p| Vec3::from(*p)).collect(),
            f.insertions.iter().map(|p| Vec3::from(*p)).collect(),
        )
    }
}

impl From<Layout> for LayoutFile {
    fn from(l: Layout) -> Self {
        LayoutFile {
            radius: l.radius,
            origins: l.origins.iter().map(|p| [p.x, p.y, p.z]).collect(),
            insertions: l.insertions.iter().map(|p| [p.x, p.y, p.z]).collect(),
        }
    }
}

/// Relative distance from the sphere that a point may have.
pub const SPHERE_TOLERANCE: f64 = 1e-9;
/// Smallest `sin(phi_n)` accepted at home.
pub const MIN_SIN_PHI_AT_HOME: f64 = 1e-6;

impl Layout {
    /// Builds and validates a layout (r in m; origins in F, insertions in M, in m).
    ///
    /// Refuses: `r <= 0` or not finite; fewer than 4 tendons; a coordinate not finite; a point off the
    /// sphere by more than a relative 1e-9; a tendon singular at home (`sin(phi) < 1e-6`, section II.B).
    /// Force closure at home (eq. 8) is checked by [`crate::model::Model::new`] and the layout files.
    pub fn new(
        radius: f64,
        origins: Vec<Vec3>,
        insertions: Vec<Vec3>,
    ) -> Result<Self, LayoutError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(LayoutError::Radius(radius));
        }
        if origins.len() != insertions.len() {
            return Err(LayoutError::CountMismatch {
                origins: origins.len(),
                insertions: insertions.len(),
            });
        }
        if origins.len() < 4 {
            return Err(LayoutError::TooFewTendons(origins.len()));
        }
        for (i, (o, ins)) in origins.iter().zip(&insertions).enumerate() {
            for (point, p) in [(Point::Origin, o), (Point::Insertion, ins)] {
                for (axis, v) in ['x', 'y', 'z'].into_iter().zip(p.iter()) {
                    if !v.is_finite() {
                        return Err(LayoutError::NotFinite {
                            tendon: i + 1,
                            point,
                            axis,
                            value: *v,
                        });
                    }
                }
                let d = p.norm();
                if (d - radius).abs() > SPHERE_TOLERANCE * radius {
                    return Err(LayoutError::OffSphere {
                        tendon: i + 1,
                        point,
                        distance: d,
                        radius,
                    });
                }
            }
        }
        for (n, (o, i)) in origins.iter().zip(&insertions).enumerate() {
            // sin(phi_n) at home, |I_n x O_n| / r^2 (section II.B)
            let s = i.cross(o).norm() / (radius * radius);
            if s < MIN_SIN_PHI_AT_HOME {
                return Err(LayoutError::SingularAtHome {
                    tendon: n + 1,
                    sin_phi: s,
                });
            }
        }
        Ok(Layout {
            radius,
            origins,
            insertions,
        })
    }

    /// A symmetric layout of `n` tendons (n even works best): origins evenly spaced in azimuth on the
    /// circle of polar angle `origin_polar` from +x (socket side: > pi/2), origin 1 in the x-y plane;
    /// insertion n on the circle of polar angle `insertion_polar` (ball's distal side: < pi/2), turned in
    /// azimuth by `+twist` for odd n and `-twist` for even n, which gives the tendons roll authority. Angles in rad.
    pub fn symmetric(
        radius: f64,
        n: usize,
        origin_polar: f64,
        insertion_polar: f64,
        twist: f64,
    ) -> Result<Self, LayoutError> {
        let point = |polar: f64, azimuth: f64| {
            Vec3::new(
                radius * polar.cos(),
                radius * polar.sin() * azimuth.cos(),
                radius * polar.sin() * azimuth.sin(),
            )
        };
        let mut origins = Vec::with_capacity(n);
        let mut insertions = Vec::with_capacity(n);
        for i in 0..n {
            let az = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            origins.push(point(origin_polar, az));
            insertions.push(point(insertion_polar, az + sign * twist));
        }
        Layout::new(radius, origins, insertions)
    }

    /// The prototype's layout: a 25 mm ball (r = 12.5 mm) and 4 tendons.
    ///
    /// Origins at polar angle [`PROTOTYPE_ORIGIN_POLAR_DEG`] from +x, insertions at
    /// [`PROTOTYPE_INSERTION_POLAR_DEG`], alternately twisted by +/-[`PROTOTYPE_TWIST_DEG`] in azimuth
    /// ([`Layout::symmetric`]). The numbers were chosen by the grid search in
    /// `examples/choose_default_layout.rs` (see the README's "Default layout"): force closure at home
    /// with equal tensions, and a force-closure workspace that covers +/-30 deg about y and z and
    /// +/-20 deg about x with the widest margin.
    pub fn prototype() -> Self {
        Layout::symmetric(
            PROTOTYPE_RADIUS,
            4,
            PROTOTYPE_ORIGIN_POLAR_DEG.to_radians(),
            PROTOTYPE_INSERTION_POLAR_DEG.to_radians(),
            PROTOTYPE_TWIST_DEG.to_radians(),
        )
        .expect("the built-in prototype layout is valid")
    }

    /// Ball radius r (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Origins `O_n` in F (m).
    #[inline]
    pub fn origins(&self) -> &[Vec3] {
        &self.origins
    }
    /// Insertions `I_n` in M (m).
    #[inline]
    pub fn insertions(&self) -> &[Vec3] {
        &self.insertions
    }
    /// Number of tendons N.
    pub fn len(&self) -> usize {
        self.origins.len()
    }
    /// Always false: a valid layout has at least 4 tendons.
    pub fn is_empty(&self) -> bool {
        self.origins.is_empty()
    }

    /// The same layout with every point turned by `rot` (origins and insertions alike). Used to check
    /// that the physics does not depend on the choice of frame.
    pub fn rotated(&self, rot: &Rotation3<f64>) -> Result<Self, LayoutError> {
        Layout::new(
            self.radius,
            self.origins.iter().map(|p| rot * p).collect(),
            self.insertions.iter().map(|p| rot * p).collect(),
        )
    }
}

/// Ball radius of the prototype (m): 25 mm aluminium round stock (paper section II.F).
pub const PROTOTYPE_RADIUS: f64 = 0.0125;
/// Polar angle of the prototype's origins from +x (deg).
pub const PROTOTYPE_ORIGIN_POLAR_DEG: f64 = 100.0;
/// Polar angle of the prototype's insertions from +x (deg).
pub const PROTOTYPE_INSERTION_POLAR_DEG: f64 = 39.0;
/// Azimuth twist between origin and insertion (deg).
pub const PROTOTYPE_TWIST_DEG: f64 = 46.0;
