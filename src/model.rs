//! The immutable model: the layout plus every parameter and option that stays fixed during a run,
//! validated once when it is built (the split MuJoCo makes between mjModel and mjData; the mutable
//! part is [`crate::dynamics::State`]). The integrator is one of the options ([`Method`], read by
//! [`crate::integrate`]), as MuJoCo keeps it in mjOption.

use crate::geometry::kinematics::rest_lengths;
use crate::geometry::{Layout, LayoutError, Registration};
use crate::statics::require_closure_at_home;
use crate::{Mat3, Vec3};
use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

/// The integration method ([`Tolerance::method`]); [`crate::integrate`] documents each.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    /// The measured winner for each case (`cargo run --release --example integrator_study`):
    /// for held inputs (`Model::step`), [`Method::Exponential`] at `rtol >= 1e-5` for calls that
    /// start with every tendon taut (it follows the tendon transient each hold restarts) and
    /// [`Method::Dopri5`] otherwise; for smooth inputs
    /// (`Model::advance`), [`Method::Rodas4`] at `rtol >= 1e-3`, where its steps are no longer
    /// limited by the stiff modes, and [`Method::Dopri5`] below (tight tolerances limit every
    /// method by accuracy, where DOPRI5's cheaper steps win).
    #[default]
    Auto,
    /// Rosenbrock RODAS4 (order 4(3), L-stable, stiffly accurate): steps over the stiff tendon modes.
    Rodas4,
    /// Explicit Dormand-Prince 5(4) with PI step control: stability-limited on stiff tendons.
    Dopri5,
    /// Exponential Runge-Kutta of order 4 (Krogstad's ETDRK4-B) with exprb43's error estimate:
    /// exact for the linearised tendon modes, its Jacobian reused from step to step (kept in
    /// [`State::linearisation`](crate::State)); one step per held 1 ms input at loose tolerances.
    Exponential,
}

/// Error control of the integrator: a step is accepted when every state component's local error is
/// below `atol + rtol * |y|` (RMS over the state; q is dimensionless, omega in rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// Relative tolerance (dimensionless), in (0, 0.1].
    pub rtol: f64,
    /// Absolute tolerance (on q: rad; on omega: rad/s), > 0.
    pub atol: f64,
    /// The integration method (default [`Method::Auto`]; absent in serialised parameters = the
    /// default).
    #[serde(default)]
    pub method: Method,
    /// The work budget of one integrator call ([`Model::step`](crate::Model::step) or
    /// [`Model::advance`](crate::Model::advance)): at most this many internal steps, accepted
    /// plus rejected, >= 1; a call that needs more is refused with
    /// [`StepError::TooManySteps`](crate::StepError::TooManySteps) and leaves the state as it
    /// was (default [`MAX_INTERNAL_STEPS`]; the FMU sets its
    /// own from its parameter `max_steps`; absent in serialised parameters = the default).
    #[serde(default = "default_max_steps")]
    pub max_steps: u32,
}

/// The default work budget of one integrator call ([`Tolerance::max_steps`]): accepted +
/// rejected internal steps, some seconds of work.
pub const MAX_INTERNAL_STEPS: u32 = 10_000_000;

fn default_max_steps() -> u32 {
    MAX_INTERNAL_STEPS
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            method: Method::default(),
            max_steps: default_max_steps(),
        }
    }
}

/// Default relative tolerance, chosen by measurement (the README's "Integrator" section): with
/// [`DEFAULT_ATOL`], 6.6e-7 rad on the hard case (`scenario::HardCase`, slack transitions held
/// over 1 ms steps) and 3.6e-7 rad on the paper's sine, where the former default (rtol 1e-4,
/// DOPRI5) gave 4.6e-6 rad on the hard case; the exponential method it selects for held inputs
/// takes 0.59x the instructions DOPRI5 took at the former default on the sine.
pub const DEFAULT_RTOL: f64 = 1e-5;
/// Default absolute tolerance.
pub const DEFAULT_ATOL: f64 = 1e-6;

/// Every parameter of the joint (SI units; contract sections 2-4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Geometry: r, O_n (F), I_n (M).
    pub layout: Layout,
    /// Axial stiffness of a tendon, EA (N).
    pub ea: f64,
    /// Route length from the actuator to the origin, L_route (m).
    pub l_route: f64,
    /// Inertia of ball and link about the ball's centre, in M, J_M (kg.m^2), symmetric positive definite.
    pub inertia: Mat3,
    /// Diagonal viscous damping in F, B (N.m.s/rad).
    pub damping: Vec3,
    /// Link mass m (kg) for the gravity torque `tau_g = (R c) x (m g)`.
    pub link_mass: f64,
    /// Centre of mass of the link c, in M (m).
    pub com: Vec3,
    /// Gravity g, in F (m/s^2).
    pub gravity: Vec3,
    /// `gamma = 1` (true) keeps the gyroscopic term `omega x (J_F omega)` of eq. 7 generalised;
    /// false is the paper's simplification (gamma = 0).
    pub gyroscopic: bool,
    /// Integrator error control.
    pub tolerance: Tolerance,
    /// Ball-socket dry friction `tau_f` (contract section 3); off by default (absent in serialised
    /// parameters = off), which keeps the contract's frictionless model.
    #[serde(default)]
    pub friction: Friction,
    /// Actuator zero offsets `h0_n` (m), one per tendon, or none (= all 0, the default; absent in
    /// serialised parameters = none): the actuator reads `h_n` where the model's eq. 2 sees
    /// `h_n + h0_n`, because an encoder's zero is never exactly where the tendon's rest length is.
    /// The model folds them into its rest lengths ([`Model::rest_lengths`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actuator_offsets: Vec<f64>,
    /// Where the rig's tracker's frames sit relative to F and M (identity by default; absent in
    /// serialised parameters = identity). The dynamics never read it: it maps the joint's
    /// orientation to what the tracker reports, for the calibration and a virtual rig's tracker.
    #[serde(default, skip_serializing_if = "Registration::is_identity")]
    pub registration: Registration,
}

/// Coulomb dry friction with stiction between ball and socket (the `tau_f` of contract section 3,
/// which the paper's section III.A names as the cause of the plateau at each reversal in Fig. 4
/// and could not simulate).
///
/// The bound is `mu r N`, with N = |sum_n t_n d_n| the magnitude of the net tendon force on the ball
/// (the tendons press the ball into its socket, so pretension raises friction): `mu_static` while
/// the joint is stuck, `mu_kinetic` while it slides. Both 0 (the default) is no friction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Static coefficient `mu_s` (dimensionless), finite and >= `mu_kinetic`.
    pub mu_static: f64,
    /// Kinetic coefficient `mu_k` (dimensionless), finite and >= 0.
    pub mu_kinetic: f64,
}

impl Friction {
    /// No friction (the contract's default model).
    pub const OFF: Friction = Friction {
        mu_static: 0.0,
        mu_kinetic: 0.0,
    };
    /// True when either coefficient is non-zero (the friction code path runs).
    pub fn is_on(&self) -> bool {
        self.mu_static != 0.0 || self.mu_kinetic != 0.0
    }
}

/// Density of 6061 aluminium (kg/m^3).
pub const ALUMINIUM_DENSITY: f64 = 2700.0;
/// Tendon axial stiffness of the prototype (N): 0.45 mm Dyneema/Nylon braid (Berkley Gorilla Braid,
/// 50 lb = 222 N break load) with about 3.7 % elongation at break gives EA = 222 N / 0.037 = 6000 N.
pub const PROTOTYPE_EA: f64 = 6000.0;
/// Route length from motor to origin (m), an estimate for the bench set-up of Fig. 3.
pub const PROTOTYPE_L_ROUTE: f64 = 0.25;
/// The link: an aluminium rod of this diameter (m) ...
pub const PROTOTYPE_LINK_DIAMETER: f64 = 0.006;
/// ... and this length (m), standing on the ball along +x of M.
pub const PROTOTYPE_LINK_LENGTH: f64 = 0.05;
/// Viscous damping of the ball in its socket (N.m.s/rad, each axis); the paper gives no value, this
/// is an estimate that leaves the tilt modes lightly damped (damping ratio about 0.2).
pub const PROTOTYPE_DAMPING: f64 = 2e-3;

impl Params {
    /// These parameters with the integrator `method` at tolerances `rtol`, `atol` (the default
    /// work budget).
    pub fn with_tolerance(self, method: Method, rtol: f64, atol: f64) -> Params {
        Params {
            tolerance: Tolerance {
                rtol,
                atol,
                method,
                ..Default::default()
            },
            ..self
        }
    }

    /// The prototype of section II.F: a 25 mm 6061 aluminium ball, an aluminium rod link
    /// ([`PROTOTYPE_LINK_DIAMETER`] x [`PROTOTYPE_LINK_LENGTH`]) along +x, the base axis vertical
    /// (g = -9.81 m/s^2 along x of F), 0.45 mm Dyneema braid tendons, gamma = 1.
    pub fn prototype() -> Params {
        let layout = Layout::prototype();
        let r = layout.radius();
        let ball_mass = ALUMINIUM_DENSITY * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let ball_j = 0.4 * ball_mass * r * r;
        let a = PROTOTYPE_LINK_DIAMETER / 2.0;
        let len = PROTOTYPE_LINK_LENGTH;
        let link_mass = ALUMINIUM_DENSITY * std::f64::consts::PI * a * a * len;
        let c = r + len / 2.0;
        let link_jxx = 0.5 * link_mass * a * a;
        let link_jyy = link_mass * (len * len / 12.0 + a * a / 4.0 + c * c);
        Params {
            layout,
            ea: PROTOTYPE_EA,
            l_route: PROTOTYPE_L_ROUTE,
            inertia: Mat3::from_diagonal(&Vec3::new(
                ball_j + link_jxx,
                ball_j + link_jyy,
                ball_j + link_jyy,
            )),
            damping: Vec3::repeat(PROTOTYPE_DAMPING),
            link_mass,
            com: Vec3::new(c, 0.0, 0.0),
            gravity: Vec3::new(-9.81, 0.0, 0.0),
            gyroscopic: true,
            tolerance: Tolerance::default(),
            friction: Friction::OFF,
            actuator_offsets: Vec::new(),
            registration: Registration::IDENTITY,
        }
    }

    /// The actuator offset `h0_n` of tendon `n` (m): 0 when none are given.
    pub fn actuator_offset(&self, n: usize) -> f64 {
        self.actuator_offsets.get(n).copied().unwrap_or(0.0)
    }
}

/// Why a model was refused. [`ModelError::parameter`] names the FMU parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The layout is refused.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// A scalar parameter is out of its range.
    #[error("parameter {name} = {value} is invalid: {reason}")]
    Parameter {
        /// Contract name (`EA`, `J_xy`, `B_z`, ...).
        name: String,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: String,
    },
}

impl ModelError {
    /// The contract/FMU name of the parameter at fault.
    pub fn parameter(&self) -> String {
        match self {
            ModelError::Layout(e) => e.parameter(),
            ModelError::Parameter { name, .. } => name.clone(),
        }
    }
    fn bad(name: &str, value: f64, reason: &str) -> ModelError {
        ModelError::Parameter {
            name: name.into(),
            value,
            reason: reason.into(),
        }
    }
}

/// The validated, immutable model. Build it with [`Model::new`].
#[derive(Debug, Clone)]
pub struct Model {
    /// This model's identity (unique among the models `Model::new` made in this process; a clone
    /// shares it): what the integrator memory kept in a [`crate::State`] is checked against.
    pub(crate) id: u64,
    pub(crate) params: Params,
    pub(crate) rest_lengths: Vec<f64>,
    pub(crate) inertia_inv: Mat3,
    pub(crate) weight: Vec3,
}

fn check(name: &str, v: f64, ok: bool, reason: &str) -> Result<(), ModelError> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(ModelError::bad(name, v, reason))
    }
}

impl Model {
    /// Validates the parameters and builds the model. Each refusal names the parameter. The
    /// layout must have force closure at home (eq. 8): without it no pretension holds the ball.
    pub fn new(params: Params) -> Result<Model, ModelError> {
        let p = &params;
        require_closure_at_home(&p.layout)?;
        check(
            "EA",
            p.ea,
            p.ea > 0.0,
            "tendon axial stiffness must be finite and > 0 N",
        )?;
        check(
            "L_route",
            p.l_route,
            p.l_route >= 0.0,
            "route length must be finite and >= 0 m",
        )?;
        for (n, b) in ["B_x", "B_y", "B_z"].iter().zip(p.damping.iter()) {
            check(
                n,
                *b,
                *b >= 0.0,
                "damping must be finite and >= 0 N.m.s/rad",
            )?;
        }
        check(
            "m_link",
            p.link_mass,
            p.link_mass >= 0.0,
            "link mass must be finite and >= 0 kg",
        )?;
        for (n, c) in ["c_x", "c_y", "c_z"].iter().zip(p.com.iter()) {
            check(n, *c, true, "must be finite")?;
        }
        for (n, g) in ["g_x", "g_y", "g_z"].iter().zip(p.gravity.iter()) {
            check(n, *g, true, "must be finite")?;
        }
        let n_tendons = p.layout.len();
        if !(p.actuator_offsets.is_empty() || p.actuator_offsets.len() == n_tendons) {
            return Err(ModelError::bad(
                "h0_1",
                p.actuator_offsets.len() as f64,
                &format!(
                    "actuator offsets: give one per tendon ({n_tendons}) or none, not {}",
                    p.actuator_offsets.len()
                ),
            ));
        }
        for (n, h0) in p.actuator_offsets.iter().enumerate() {
            check(
                &format!("h0_{}", n + 1),
                *h0,
                true,
                "actuator offset must be finite (m)",
            )?;
        }
        if let Some((name, value, reason)) = p.registration.invalid() {
            return Err(ModelError::bad(&name, value, reason));
        }
        let f = p.friction;
        check(
            "mu_k",
            f.mu_kinetic,
            f.mu_kinetic >= 0.0,
            "kinetic friction coefficient must be finite and >= 0",
        )?;
        check(
            "mu_s",
            f.mu_static,
            f.mu_static >= f.mu_kinetic,
            "static friction coefficient must be finite and >= mu_k",
        )?;
        let tol = p.tolerance;
        check(
            "rtol",
            tol.rtol,
            tol.rtol > 0.0 && tol.rtol <= 0.1,
            "must be in (0, 0.1]",
        )?;
        check("atol", tol.atol, tol.atol > 0.0, "must be finite and > 0")?;
        check(
            "max_steps",
            tol.max_steps as f64,
            tol.max_steps >= 1,
            "the integrator's budget of internal steps per call must be >= 1",
        )?;
        let j = &p.inertia;
        let names = [
            ((0, 0), "J_xx"),
            ((1, 1), "J_yy"),
            ((2, 2), "J_zz"),
            ((0, 1), "J_xy"),
            ((0, 2), "J_xz"),
            ((1, 2), "J_yz"),
        ];
        for ((r, c), n) in names {
            check(n, j[(r, c)], true, "must be finite")?;
            if (j[(r, c)] - j[(c, r)]).abs() > 1e-12 * j.norm() {
                return Err(ModelError::bad(
                    n,
                    j[(r, c)],
                    "the inertia tensor must be symmetric",
                ));
            }
        }
        for (i, n) in ["J_xx", "J_yy", "J_zz"].iter().enumerate() {
            check(
                n,
                j[(i, i)],
                j[(i, i)] > 0.0,
                "a principal moment must be > 0 kg.m2",
            )?;
        }
        let Some(chol) = j.cholesky() else {
            return Err(ModelError::bad(
                "J_xy",
                j[(0, 1)],
                "the inertia tensor J_M must be positive definite",
            ));
        };
        let eig = j.symmetric_eigenvalues();
        let tr = eig.sum();
        if eig.iter().any(|e| 2.0 * e > tr * (1.0 + 1e-9)) {
            return Err(ModelError::bad(
                "J_xx",
                j[(0, 0)],
                "the principal moments violate the triangle inequality (I1 + I2 >= I3): no rigid body has this inertia",
            ));
        }
        let inertia_inv = chol.inverse();
        static MODELS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        Ok(Model {
            id: MODELS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            rest_lengths: rest_lengths(&p.layout)
                .iter()
                .enumerate()
                .map(|(n, l0)| l0 - p.actuator_offset(n))
                .collect(),
            weight: p.gravity * p.link_mass,
            inertia_inv,
            params,
        })
    }

    /// The model of the prototype ([`Params::prototype`]).
    pub fn prototype() -> Model {
        Model::new(Params::prototype()).expect("the prototype parameters are valid")
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.params.layout
    }
    /// Number of tendons N.
    pub fn n_tendons(&self) -> usize {
        self.params.layout.len()
    }
    /// Rest lengths as the actuators see them (m): `L0_n - h0_n`, eq. 2's `L0_n` less the
    /// actuator offset ([`Params::actuator_offsets`]), so that the stretch `h_n - (L0_n - h0_n -
    /// L_n)` is eq. 2's with the actuator at `h_n + h0_n`.
    pub fn rest_lengths(&self) -> &[f64] {
        &self.rest_lengths
    }

    /// Inverse kinematics of inextensible tendons for this model's actuators (m): `h_n = L0_n -
    /// h0_n - L_n(R)`, eq. 2 with the actuator offsets ([`crate::geometry::kinematics::actuator_positions`] is the
    /// layout's, without them).
    pub fn actuator_positions(&self, rot: &Rotation3<f64>) -> Vec<f64> {
        crate::geometry::kinematics::arc_lengths(self.layout(), rot)
            .iter()
            .zip(&self.rest_lengths)
            .map(|(l, l0)| l0 - l)
            .collect()
    }
}
