//! The plant `TendonJoint`: the library's [`Model`] with its integrator state, in co-simulation
//! and model exchange, with FMU state; in co-simulation the rig bridge may run beside it.

use crate::error::{FmuError, FmuResult, Refusal, StateError};
use crate::log::category;
use crate::model::{Context, FmuModel};
use crate::rig::{self, Measured, WireProtocol, ZenohMode};
use crate::state_format::Fields;
use crate::status::{Interface, Mode, Status};
use crate::values::Lookup;
use modeldescription::plant::Role;
use modeldescription::{J_ENTRIES, N_EVENT_INDICATORS, N_STATES, N_TENDONS};
use nalgebra::{Quaternion, UnitQuaternion};
use tendon_joint::dynamics::state::quaternion_normalisable;
use tendon_joint::{Inputs, Layout, Linearisation, Model, Params, State, Vec3};

type Cx = Context<Role>;

/// The plant's state between calls.
pub struct Plant {
    /// h and tau_ext as the model sees them (in shadow mode h follows the rig, not the inputs).
    inputs: Inputs,
    /// Built at exitInitializationMode, or on demand in Initialization mode (so that initial
    /// unknowns can be read).
    model: Option<Model>,
    /// Co-simulation state (also the initial state of model exchange).
    sim: State,
    /// Model-exchange continuous states [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z].
    y: [f64; N_STATES],
    /// Model-exchange time.
    me_time: f64,
    /// The Zenoh rig bridge, open between exitInitializationMode and terminate / reset / free,
    /// with the settings it was opened with.
    rig: Option<(rig::Link, rig::Settings)>,
    /// The rig's measurements at the end of the last doStep.
    measured: Measured,
}

/// The plant's fields of format version 1, then `more`.
macro_rules! saved_fields {
    ($($more:expr),*) => {
        &[
            ("q", 4),
            ("omega", 3),
            ("time", 1),
            ("step hint", 1),
            ("a continuous state", N_STATES),
            ("time (model exchange)", 1),
            $($more),*
        ]
    };
}

/// The plant's part of an FMU state of format version 1 (see [`crate::state_format`]).
pub(crate) const SAVED_V1: Fields = saved_fields!();

/// Its part since version 2: version 1's, and the exponential integrator's linearisation (a flag
/// 0/1, the step size it was last used with, then the Jacobian by rows; zeros without one).
pub(crate) const SAVED: Fields = saved_fields!(("linearisation", 2 + N_STATES * N_STATES));

/// Where the linearisation starts in the saved fields.
const AT_LINEARISATION: usize = 9 + N_STATES + 1;

/// [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z] of a library state.
pub fn pack(s: &State) -> [f64; N_STATES] {
    [s.q.w, s.q.i, s.q.j, s.q.k, s.omega.x, s.omega.y, s.omega.z]
}

/// The FMU's variables for a registration field the library names (`registration.base[2]` is
/// `reg_base_z`; a whole rotation, `registration.marker`, is `reg_marker_x/y/z`).
fn registration_variables(library: &str) -> Option<String> {
    let rest = library.strip_prefix("registration.")?;
    let (which, index) = match rest.split_once('[') {
        Some((w, i)) => (w, i.strip_suffix(']')?.parse::<usize>().ok()),
        None => (rest, None),
    };
    Some(match index {
        Some(a) => format!("reg_{which}_{}", ["x", "y", "z"].get(a)?),
        None => format!("reg_{which}_x/y/z"),
    })
}

fn at_rest() -> State {
    State {
        q: UnitQuaternion::identity(),
        omega: Vec3::zeros(),
        time: 0.0,
        step_hint: 0.0,
        linearisation: None,
    }
}

impl Plant {
    /// The library parameters from the current values, with the given (validated) layout. Fields
    /// the FMU has no variables for keep the prototype's values.
    fn params_with(cx: &Cx, layout: Layout) -> Params {
        let v = |r: Role| cx.values.of(r);
        let mut inertia = nalgebra::Matrix3::zeros();
        for (i, j, _) in J_ENTRIES {
            inertia[(i, j)] = v(Role::Inertia(i, j));
            inertia[(j, i)] = v(Role::Inertia(i, j));
        }
        let axes = |f: fn(usize) -> Role| Vec3::new(v(f(0)), v(f(1)), v(f(2)));
        let mut p = Params::prototype();
        p.layout = layout;
        p.ea = v(Role::Ea);
        p.l_route = v(Role::LRoute);
        p.actuator_offsets = (0..N_TENDONS).map(|k| v(Role::ActuatorOffset(k))).collect();
        p.registration = tendon_joint::geometry::Registration {
            base: std::array::from_fn(|a| v(Role::RegistrationBase(a))),
            marker: std::array::from_fn(|a| v(Role::RegistrationMarker(a))),
        };
        p.inertia = inertia;
        p.damping = axes(Role::Damping);
        p.link_mass = v(Role::LinkMass);
        p.com = axes(Role::Com);
        p.gravity = axes(Role::Gravity);
        p.gyroscopic = v(Role::Gyroscopic) != 0.0;
        // the importer's tolerance (setupExperiment / enterInitializationMode) replaces rtol
        p.tolerance.rtol = cx.experiment.tolerance.unwrap_or(v(Role::Rtol));
        p.tolerance.atol = v(Role::Atol);
        // a whole number in [1, u32::MAX], checked by build_model
        p.tolerance.max_steps = v(Role::MaxSteps) as u32;
        p.friction = tendon_joint::Friction {
            mu_static: v(Role::FrictionStatic),
            mu_kinetic: v(Role::FrictionKinetic),
        };
        p
    }

    /// Build (validate) the model from the current parameter values. Errors name the parameter.
    fn build_model(cx: &Cx) -> FmuResult<Model> {
        let v = |r: Role| cx.values.of(r);
        let point =
            |f: fn(usize, usize) -> Role, k: usize| Vec3::new(v(f(k, 0)), v(f(k, 1)), v(f(k, 2)));
        let origins: Vec<Vec3> = (0..N_TENDONS).map(|k| point(Role::Origin, k)).collect();
        let insertions: Vec<Vec3> = (0..N_TENDONS).map(|k| point(Role::Insertion, k)).collect();
        let max_steps = v(Role::MaxSteps);
        if !(max_steps >= 1.0 && max_steps <= u32::MAX as f64 && max_steps.fract() == 0.0) {
            return Err(FmuError::ParameterRefused {
                name: "max_steps".into(),
                source: Refusal::Model(tendon_joint::ModelError::Parameter {
                    name: "max_steps".into(),
                    value: max_steps,
                    reason: format!(
                        "must be a whole number of internal steps in [1, {}]",
                        u32::MAX
                    ),
                }),
            });
        }
        let layout = Layout::new(v(Role::Radius), origins, insertions).map_err(|e| {
            FmuError::ParameterRefused {
                name: e.parameter(),
                source: Refusal::Layout(e),
            }
        })?;
        Model::new(Plant::params_with(cx, layout)).map_err(|e| {
            let name = match e.parameter() {
                n if n == "rtol" && cx.experiment.tolerance.is_some() => {
                    "rtol (the importer's tolerance)".to_string()
                }
                n => registration_variables(&n).unwrap_or(n),
            };
            FmuError::ParameterRefused {
                name,
                source: Refusal::Model(e),
            }
        })
    }

    fn initial_state(&mut self, cx: &Cx, model: &Model) {
        let theta = [Role::Theta0(0), Role::Theta0(1), Role::Theta0(2)].map(|r| cx.values.of(r));
        let omega = Vec3::new(
            cx.values.of(Role::Omega0(0)),
            cx.values.of(Role::Omega0(1)),
            cx.values.of(Role::Omega0(2)),
        );
        let mut s = model.initial_state(theta, omega);
        s.time = cx.experiment.start_time;
        self.y = pack(&s);
        self.me_time = cx.experiment.start_time;
        self.sim = s;
    }

    /// The model, built on demand in Initialization mode (so that initial unknowns can be read).
    fn ensure_model(&mut self, cx: &Cx) -> FmuResult<&Model> {
        if self.model.is_none() {
            let m = Plant::build_model(cx)?;
            self.initial_state(cx, &m);
            self.model = Some(m);
        }
        Ok(self.model.as_ref().expect("just built"))
    }

    fn sync_inputs(&mut self, cx: &Cx) {
        for k in 0..N_TENDONS {
            self.inputs.h[k] = cx.values.of(Role::H(k));
        }
        for a in 0..3 {
            self.inputs.tau_ext[a] = cx.values.of(Role::TauExt(a));
        }
    }

    /// The bridge parameters, checked.
    fn rig_settings(cx: &Cx) -> FmuResult<rig::Settings> {
        Ok(rig::Settings {
            mode: ZenohMode::parse(cx.values.string_of(Role::ZenohMode))?,
            connect: cx.values.string_of(Role::ZenohConnect).to_string(),
            config: cx.values.string_of(Role::ZenohConfig).to_string(),
            rig_id: cx.values.string_of(Role::RigId).to_string(),
            realtime: cx.values.of(Role::Realtime) != 0.0,
            timeout: cx.values.of(Role::RigTimeout),
            protocol: WireProtocol::parse(cx.values.string_of(Role::ZenohProtocol))?,
            ros_namespace: cx.values.string_of(Role::RosNamespace).to_string(),
        })
    }

    fn shadowing(&self, cx: &Cx) -> bool {
        self.rig.is_some() && cx.values.string_of(Role::ZenohMode) == "shadow"
    }

    /// The state the outputs are computed from: CS: the integrator state; ME: the continuous states
    /// (quaternion normalised).
    fn current_state(&self, cx: &Cx) -> FmuResult<State> {
        match cx.interface {
            Interface::CoSimulation => Ok(self.sim),
            Interface::ModelExchange => {
                if !quaternion_normalisable(&[self.y[0], self.y[1], self.y[2], self.y[3]]) {
                    return Err(FmuError::BadQuaternionStates);
                }
                let q = Quaternion::new(self.y[0], self.y[1], self.y[2], self.y[3]);
                Ok(State {
                    q: UnitQuaternion::new_normalize(q),
                    omega: Vec3::new(self.y[4], self.y[5], self.y[6]),
                    time: self.me_time,
                    step_hint: self.sim.step_hint,
                    linearisation: None,
                })
            }
        }
    }

    fn state_vector(&self, cx: &Cx) -> [f64; N_STATES] {
        match cx.interface {
            Interface::CoSimulation => pack(&self.sim),
            Interface::ModelExchange => self.y,
        }
    }

    fn derivatives(&mut self, cx: &Cx) -> FmuResult<[f64; N_STATES]> {
        self.ensure_model(cx)?;
        let y = self.state_vector(cx);
        let m = self.model.as_ref().expect("ensured");
        Ok(m.derivatives(&y, &self.inputs)?)
    }

    fn stretches(&mut self, cx: &Cx) -> FmuResult<Vec<f64>> {
        self.ensure_model(cx)?;
        let s = self.current_state(cx)?;
        let m = self.model.as_ref().expect("ensured");
        Ok(m.stretches(&s.q, &self.inputs))
    }
}

impl FmuModel for Plant {
    type Role = Role;
    const N_STATES: usize = N_STATES;
    const N_EVENT_INDICATORS: usize = N_EVENT_INDICATORS;
    const SAVED: Fields = SAVED;
    const SAVED_V1: Fields = SAVED_V1;

    fn new(cx: &Cx) -> Plant {
        let mut p = Plant {
            inputs: Inputs::zeros(N_TENDONS),
            model: None,
            sim: at_rest(),
            y: pack(&at_rest()),
            me_time: 0.0,
            rig: None,
            measured: Measured::default(),
        };
        p.sync_inputs(cx);
        p
    }

    fn start_at(&mut self, time: f64) {
        self.sim.time = time;
        self.me_time = time;
    }

    fn time(&self, cx: &Cx) -> f64 {
        match cx.interface {
            Interface::CoSimulation => self.sim.time,
            Interface::ModelExchange => self.me_time,
        }
    }

    /// Builds the model (a parameter the library refuses fails here, named), the initial state,
    /// and opens the rig bridge when zenoh_mode is not off.
    fn exit_initialization_mode(&mut self, cx: &Cx) -> FmuResult {
        let model = Plant::build_model(cx)?;
        let friction = model.params().friction;
        if cx.interface == Interface::ModelExchange && friction.is_on() {
            return Err(FmuError::FrictionNeedsCoSimulation {
                mu_s: friction.mu_static,
                mu_k: friction.mu_kinetic,
            });
        }
        model
            .check_inputs(&self.inputs)
            .map_err(FmuError::InputsRefused)?;
        let bridge = Plant::rig_settings(cx)?;
        self.initial_state(cx, &model);
        self.model = Some(model);
        if bridge.mode != ZenohMode::Off {
            if cx.interface == Interface::ModelExchange {
                return Err(FmuError::BridgeNeedsCoSimulation(
                    cx.values.string_of(Role::ZenohMode).to_string(),
                ));
            }
            let mut link = rig::Link::open(&bridge, cx.experiment.start_time)?;
            for note in link.take_notes() {
                cx.log.log(Status::Ok, category::EVENTS, &note);
            }
            self.measured = link.measured();
            self.rig = Some((link, bridge));
        }
        Ok(())
    }

    /// Refuses inputs the model cannot take (e.g. no free tendon length), naming the input.
    fn check_inputs(&self, cx: &Cx, changes: &[(usize, f64)]) -> FmuResult {
        let Some(m) = &self.model else {
            return Ok(());
        };
        let mut trial = self.inputs.clone();
        for &(i, x) in changes {
            match cx.values.roles().role(i) {
                Role::H(k) => trial.h[k] = x,
                Role::TauExt(a) => trial.tau_ext[a] = x,
                _ => {}
            }
        }
        Ok(m.check_inputs(&trial)?)
    }

    fn values_set(&mut self, cx: &Cx, changes: &[(usize, f64)], parameters: bool) {
        let shadowing = self.shadowing(cx);
        for &(i, x) in changes {
            match cx.values.roles().role(i) {
                // shadow mode: the model follows the rig's measured/tendon, not the inputs
                Role::H(k) if !shadowing => self.inputs.h[k] = x,
                Role::TauExt(a) => self.inputs.tau_ext[a] = x,
                _ => {}
            }
        }
        if parameters {
            // Initialization mode: rebuild on demand with the new values.
            self.model = None;
        }
    }

    fn check_string(&self, role: Role, value: &str) -> FmuResult {
        match role {
            Role::ZenohMode => {
                ZenohMode::parse(value)?;
            }
            Role::ZenohProtocol => {
                WireProtocol::parse(value)?;
            }
            _ => {}
        }
        Ok(())
    }

    fn get_float64(&mut self, cx: &Cx, vars: Lookup<'_, Role>, out: &mut [f64]) -> FmuResult {
        // evaluated once per call, when the first variable that needs it is reached
        let mut outputs = None;
        let mut derivatives: Option<[f64; N_STATES]> = None;
        let mut stretches: Option<Vec<f64>> = None;
        for (k, found) in vars.enumerate() {
            let found = found?;
            out[k] = match found.role {
                Role::Time => self.time(cx),
                Role::StateQ(c) => {
                    self.ensure_model(cx)?;
                    self.state_vector(cx)[c]
                }
                role @ (Role::Theta(_)
                | Role::Omega(_)
                | Role::Q(_)
                | Role::Tension(_)
                | Role::ArcLength(_)
                | Role::SingularityMargin) => {
                    if outputs.is_none() {
                        self.ensure_model(cx)?;
                        let s = self.current_state(cx)?;
                        let m = self.model.as_ref().expect("ensured");
                        outputs = Some(m.outputs(&s, &self.inputs));
                    }
                    let o: &tendon_joint::Outputs = outputs.as_ref().expect("computed");
                    match role {
                        Role::Theta(j) => o.theta[j],
                        Role::Omega(a) => match cx.interface {
                            // the state itself (exactly what setContinuousStates gave)
                            Interface::ModelExchange => self.y[4 + a],
                            Interface::CoSimulation => o.omega[a],
                        },
                        Role::Q(j) => o.q[j],
                        Role::Tension(n) => o.tensions[n],
                        Role::ArcLength(n) => o.arc_lengths[n],
                        _ => o.singularity_margin,
                    }
                }
                Role::Derivative(j) => {
                    if derivatives.is_none() {
                        derivatives = Some(self.derivatives(cx)?);
                    }
                    derivatives.expect("computed")[j]
                }
                Role::Stretch(n) => {
                    if stretches.is_none() {
                        stretches = Some(self.stretches(cx)?);
                    }
                    stretches.as_ref().expect("computed")[n]
                }
                Role::MeasTheta(j) => self.measured.theta[j],
                Role::MeasH(n) => self.measured.h[n],
                Role::MeasAge => self.measured.age,
                _ => cx.values.real(found.index),
            };
        }
        Ok(())
    }

    fn get_boolean(&mut self, cx: &Cx, vars: Lookup<'_, Role>, out: &mut [bool]) -> FmuResult {
        for (k, found) in vars.enumerate() {
            let found = found?;
            out[k] = match found.role {
                Role::RigAlive => self.measured.alive,
                _ => cx.values.real(found.index) != 0.0,
            };
        }
        Ok(())
    }

    fn do_step(&mut self, cx: &Cx, t: f64, dt: f64) -> FmuResult {
        let model = self.model.as_ref().expect("Step mode has a model");
        if let Some((link, _)) = self.rig.as_mut() {
            let stepped = link.step(model, &mut self.sim, &mut self.inputs, t, dt);
            self.measured = link.measured();
            for note in link.take_notes() {
                cx.log.log(Status::Warning, category::WARNING, &note);
            }
            return stepped;
        }
        model
            .step(&mut self.sim, dt, &self.inputs)
            .map_err(FmuError::step_failed(t, dt, &self.sim, &self.inputs))?;
        Ok(())
    }

    /// Closes the rig bridge, if open.
    fn terminate(&mut self, cx: &Cx) -> FmuResult {
        match self.rig.take() {
            Some((link, _)) => {
                let r = link.close();
                cx.log
                    .log(Status::Ok, category::EVENTS, "zenoh bridge closed");
                Ok(r?)
            }
            None => Ok(()),
        }
    }

    fn set_time(&mut self, time: f64) {
        self.me_time = time;
    }

    fn set_continuous_states(&mut self, cx: &Cx, x: &[f64]) -> FmuResult {
        let t = cx.values.table();
        for (&vr, &v) in t.state_vrs().iter().zip(x) {
            if !v.is_finite() {
                let name = &t.by_vr(vr).expect("state vr").name;
                return Err(FmuError::not_finite(format!("continuous state {name}"), v));
            }
        }
        if !quaternion_normalisable(&[x[0], x[1], x[2], x[3]]) {
            return Err(FmuError::ZeroQuaternionStates);
        }
        self.y.copy_from_slice(x);
        Ok(())
    }

    fn get_continuous_states(&mut self, cx: &Cx, out: &mut [f64]) -> FmuResult {
        self.ensure_model(cx)?;
        out.copy_from_slice(&self.y);
        Ok(())
    }

    fn get_derivatives(&mut self, cx: &Cx, out: &mut [f64]) -> FmuResult {
        out.copy_from_slice(&self.derivatives(cx)?);
        Ok(())
    }

    /// The stretches s_n.
    fn get_event_indicators(&mut self, cx: &Cx, out: &mut [f64]) -> FmuResult {
        out.copy_from_slice(&self.stretches(cx)?);
        Ok(())
    }

    fn save(&self, out: &mut Vec<f64>) {
        let s = &self.sim;
        out.extend([s.q.w, s.q.i, s.q.j, s.q.k]);
        out.extend([s.omega.x, s.omega.y, s.omega.z, s.time, s.step_hint]);
        out.extend(self.y);
        out.push(self.me_time);
        match &s.linearisation {
            Some(l) => {
                out.extend([1.0, l.step()]);
                out.extend(l.jacobian().iter().flatten());
            }
            None => out.extend([0.0; 2 + N_STATES * N_STATES]),
        }
    }

    fn check_saved(&self, saved: &[f64]) -> Result<(), StateError> {
        let qn = saved[..4].iter().map(|x| x * x).sum::<f64>().sqrt();
        if (qn - 1.0).abs() > 1e-9 {
            return Err(StateError::QuaternionNorm(qn));
        }
        if let Some(&flag) = saved.get(AT_LINEARISATION) {
            let rest = &saved[AT_LINEARISATION + 1..];
            let step = rest[0];
            if !(flag == 1.0 && step >= 0.0 || flag == 0.0 && rest.iter().all(|x| x.to_bits() == 0))
            {
                return Err(StateError::Linearisation(flag));
            }
        }
        Ok(())
    }

    /// A state of a running mode (Step, Event, Continuous-Time) with the bridge on needs this
    /// instance's bridge open: a terminated instance, or one not initialised yet, has none, and
    /// continuing without it would silently drive or shadow no rig. A state of any other mode
    /// closes an open bridge (exitInitializationMode opens it again), as terminate does.
    fn restore(&mut self, cx: &Cx, mode: Mode, saved: &[f64]) -> FmuResult {
        let running = matches!(mode, Mode::Step | Mode::Event | Mode::ContinuousTime);
        if running {
            // the state's bridge settings (its strings and values, now in cx)
            let wanted = Plant::rig_settings(cx)?;
            match &self.rig {
                None if wanted.mode != ZenohMode::Off => {
                    return Err(FmuError::StateNeedsBridge {
                        mode,
                        zenoh_mode: cx.values.string_of(Role::ZenohMode).to_string(),
                    })
                }
                Some((_, open)) if *open != wanted => {
                    return Err(FmuError::StateBridgeDiffers {
                        saved: wanted.describe(),
                        open: open.describe(),
                    })
                }
                _ => {}
            }
        }
        let model = if mode.has_model() {
            Some(Plant::build_model(cx)?)
        } else {
            None
        };
        if !running {
            if let Err(e) = self.terminate(cx) {
                // the state is restored all the same; the bridge is closed either way
                cx.log.log(
                    Status::Warning,
                    category::WARNING,
                    &format!(
                        "restoring an FMU state of mode {mode:?} closed the Zenoh bridge: {e}"
                    ),
                );
            }
        }
        self.model = model;
        self.sync_inputs(cx);
        self.sim = State {
            // exactly the saved bits: no renormalisation, for bit-exact continuation
            q: UnitQuaternion::new_unchecked(Quaternion::new(
                saved[0], saved[1], saved[2], saved[3],
            )),
            omega: Vec3::new(saved[4], saved[5], saved[6]),
            time: saved[7],
            step_hint: saved[8],
            // a state of format version 1 has none: the integrator forms one
            linearisation: (saved.get(AT_LINEARISATION) == Some(&1.0)).then(|| {
                let jac = &saved[AT_LINEARISATION + 2..];
                Linearisation::from_jacobian(
                    std::array::from_fn(|i| std::array::from_fn(|j| jac[N_STATES * i + j])),
                    saved[AT_LINEARISATION + 1],
                )
            }),
        };
        self.y.copy_from_slice(&saved[9..9 + N_STATES]);
        self.me_time = saved[9 + N_STATES];
        Ok(())
    }
}
