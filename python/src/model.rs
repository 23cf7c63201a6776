//! `Params`, `Model`, `Simulator` and `simulate`: the joint's dynamics (eq. 7, generalised) as the
//! library integrates it.

use crate::arrays::{
    array3, finite, first_error, interruptible, map_poses, out, rows, values, vec3, vector, Floats,
    Poses,
};
use crate::errors::{bad, IntoPyResult};
use crate::layout::PyLayout;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use tj::equilibrium::{static_forward_kinematics, FkOptions};
use tj::geometry::rotation::{angles_from_quaternion, quaternion_from_wxyz, quaternion_wxyz};
use tj::scenario::{self, Reference, Sample, Scenario};
use tj::{Inputs, Mat3, Method, Model, Params, State, Vec3};

type Array<'py> = Bound<'py, PyArrayDyn<f64>>;

/// Every parameter of the joint (SI units); `Model(params)` validates them.
#[pyclass(name = "Params", module = "tendon_joint", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyParams {
    pub inner: Params,
}

fn method_name(m: Method) -> &'static str {
    match m {
        Method::Auto => "auto",
        Method::Rodas4 => "rodas4",
        Method::Dopri5 => "dopri5",
        Method::Exponential => "exponential",
    }
}

fn mat3(name: &str, a: &Floats<'_>) -> PyResult<Mat3> {
    let (v, shape) = values(name, a)?;
    if shape != [3, 3] {
        return Err(bad(format!("{name} must have shape (3, 3); got {shape:?}")));
    }
    Ok(Mat3::from_row_slice(&v))
}

#[pymethods]
impl PyParams {
    /// Parameters: the prototype's (`Params.prototype()`), with the ones given replaced.
    #[new]
    #[pyo3(signature = (layout=None, *, ea=None, l_route=None, inertia=None, damping=None,
        link_mass=None, com=None, gravity=None, gyroscopic=None, rtol=None, atol=None,
        method=None, mu_static=None, mu_kinetic=None, max_steps=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        layout: Option<PyLayout>,
        ea: Option<f64>,
        l_route: Option<f64>,
        inertia: Option<Floats<'_>>,
        damping: Option<Floats<'_>>,
        link_mass: Option<f64>,
        com: Option<Floats<'_>>,
        gravity: Option<Floats<'_>>,
        gyroscopic: Option<bool>,
        rtol: Option<f64>,
        atol: Option<f64>,
        method: Option<&str>,
        mu_static: Option<f64>,
        mu_kinetic: Option<f64>,
        max_steps: Option<u32>,
    ) -> PyResult<Self> {
        PyParams {
            inner: Params::prototype(),
        }
        .replace(
            layout, ea, l_route, inertia, damping, link_mass, com, gravity, gyroscopic, rtol, atol,
            method, mu_static, mu_kinetic, max_steps,
        )
    }

    /// The prototype of section II.F.
    #[staticmethod]
    fn prototype() -> Self {
        PyParams {
            inner: Params::prototype(),
        }
    }

    /// A copy with the given parameters replaced.
    #[pyo3(signature = (layout=None, *, ea=None, l_route=None, inertia=None, damping=None,
        link_mass=None, com=None, gravity=None, gyroscopic=None, rtol=None, atol=None,
        method=None, mu_static=None, mu_kinetic=None, max_steps=None))]
    #[allow(clippy::too_many_arguments)]
    fn replace(
        &self,
        layout: Option<PyLayout>,
        ea: Option<f64>,
        l_route: Option<f64>,
        inertia: Option<Floats<'_>>,
        damping: Option<Floats<'_>>,
        link_mass: Option<f64>,
        com: Option<Floats<'_>>,
        gravity: Option<Floats<'_>>,
        gyroscopic: Option<bool>,
        rtol: Option<f64>,
        atol: Option<f64>,
        method: Option<&str>,
        mu_static: Option<f64>,
        mu_kinetic: Option<f64>,
        max_steps: Option<u32>,
    ) -> PyResult<Self> {
        let mut p = self.inner.clone();
        if let Some(l) = layout {
            p.layout = l.inner;
        }
        if let Some(v) = ea {
            p.ea = v;
        }
        if let Some(v) = l_route {
            p.l_route = v;
        }
        if let Some(v) = inertia {
            p.inertia = mat3("inertia", &v)?;
        }
        if let Some(v) = damping {
            p.damping = vec3("damping", Some(&v))?;
        }
        if let Some(v) = link_mass {
            p.link_mass = v;
        }
        if let Some(v) = com {
            p.com = vec3("com", Some(&v))?;
        }
        if let Some(v) = gravity {
            p.gravity = vec3("gravity", Some(&v))?;
        }
        if let Some(v) = gyroscopic {
            p.gyroscopic = v;
        }
        if let Some(v) = rtol {
            p.tolerance.rtol = v;
        }
        if let Some(v) = atol {
            p.tolerance.atol = v;
        }
        if let Some(v) = max_steps {
            p.tolerance.max_steps = v;
        }
        if let Some(m) = method {
            p.tolerance.method = match m {
                "auto" => Method::Auto,
                "rodas4" => Method::Rodas4,
                "dopri5" => Method::Dopri5,
                "exponential" => Method::Exponential,
                _ => {
                    return Err(bad(format!(
                    "method = {m:?}: must be \"auto\", \"exponential\", \"rodas4\" or \"dopri5\""
                )))
                }
            };
        }
        if let Some(v) = mu_static {
            p.friction.mu_static = v;
        }
        if let Some(v) = mu_kinetic {
            p.friction.mu_kinetic = v;
        }
        Ok(PyParams { inner: p })
    }

    #[getter]
    fn layout(&self) -> PyLayout {
        PyLayout {
            inner: self.inner.layout.clone(),
        }
    }
    #[getter]
    fn ea(&self) -> f64 {
        self.inner.ea
    }
    #[getter]
    fn l_route(&self) -> f64 {
        self.inner.l_route
    }
    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> Array<'py> {
        let j = &self.inner.inertia;
        out(py, vec![3, 3], (0..9).map(|k| j[(k / 3, k % 3)]).collect())
    }
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], self.inner.damping.as_slice().to_vec())
    }
    #[getter]
    fn link_mass(&self) -> f64 {
        self.inner.link_mass
    }
    #[getter]
    fn com<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], self.inner.com.as_slice().to_vec())
    }
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], self.inner.gravity.as_slice().to_vec())
    }
    #[getter]
    fn gyroscopic(&self) -> bool {
        self.inner.gyroscopic
    }
    #[getter]
    fn rtol(&self) -> f64 {
        self.inner.tolerance.rtol
    }
    #[getter]
    fn atol(&self) -> f64 {
        self.inner.tolerance.atol
    }
    #[getter]
    fn max_steps(&self) -> u32 {
        self.inner.tolerance.max_steps
    }
    #[getter]
    fn method(&self) -> &'static str {
        method_name(self.inner.tolerance.method)
    }
    #[getter]
    fn mu_static(&self) -> f64 {
        self.inner.friction.mu_static
    }
    #[getter]
    fn mu_kinetic(&self) -> f64 {
        self.inner.friction.mu_kinetic
    }

    /// The parameters as JSON (the library's serde form; floats round-trip exactly).
    fn to_json(&self) -> String {
        serde_json::to_string(&self.inner).expect("parameters serialise")
    }

    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let inner: Params = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        Ok(PyParams { inner })
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let ctor = py.get_type::<PyParams>().getattr("from_json")?;
        Ok((ctor, PyTuple::new(py, [slf.get().to_json()])?))
    }

    fn __repr__(&self) -> String {
        format!(
            "Params(n_tendons={}, ea={}, l_route={}, link_mass={}, rtol={}, atol={}, method={:?})",
            self.inner.layout.len(),
            self.inner.ea,
            self.inner.l_route,
            self.inner.link_mass,
            self.inner.tolerance.rtol,
            self.inner.tolerance.atol,
            method_name(self.inner.tolerance.method)
        )
    }
}

/// The validated, immutable model: `Model(params)` refuses invalid parameters by name.
#[pyclass(name = "Model", module = "tendon_joint", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyModel {
    pub inner: Model,
}

impl PyModel {
    /// Checks that `h` has one value per tendon.
    fn inputs(&self, h: &Floats<'_>, tau_ext: Option<&Floats<'_>>) -> PyResult<Inputs> {
        Ok(Inputs {
            h: vector("h", h, Some(self.inner.n_tendons()))?,
            tau_ext: vec3("tau_ext", tau_ext)?,
        })
    }
}

#[pymethods]
impl PyModel {
    #[new]
    #[pyo3(signature = (params=None))]
    fn new(params: Option<PyParams>) -> PyResult<Self> {
        let p = params.map_or_else(Params::prototype, |p| p.inner);
        Ok(PyModel {
            inner: Model::new(p).py()?,
        })
    }

    #[staticmethod]
    fn prototype() -> Self {
        PyModel {
            inner: Model::prototype(),
        }
    }

    #[getter]
    fn params(&self) -> PyParams {
        PyParams {
            inner: self.inner.params().clone(),
        }
    }

    #[getter]
    fn layout(&self) -> PyLayout {
        PyLayout {
            inner: self.inner.layout().clone(),
        }
    }

    #[getter]
    fn n_tendons(&self) -> usize {
        self.inner.n_tendons()
    }

    #[getter]
    fn rest_lengths<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(
            py,
            vec![self.inner.n_tendons()],
            self.inner.rest_lengths().to_vec(),
        )
    }

    /// Static forward kinematics: the stable equilibrium for actuator positions `h` (m) and an
    /// external torque `tau_ext` (N.m, F), with the model's gravity load.
    #[pyo3(signature = (h, tau_ext=None, *, torque_tolerance=1e-12, max_iterations=200))]
    fn static_forward_kinematics<'py>(
        &self,
        py: Python<'py>,
        h: Floats<'py>,
        tau_ext: Option<Floats<'py>>,
        torque_tolerance: f64,
        max_iterations: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let inputs = self.inputs(&h, tau_ext.as_ref())?;
        if !(torque_tolerance.is_finite() && torque_tolerance > 0.0) {
            return Err(bad(format!(
                "torque_tolerance = {torque_tolerance} N.m: must be finite and > 0"
            )));
        }
        let opts = FkOptions {
            torque_tolerance,
            max_iterations: max_iterations.min(100_000),
            initial: None,
        };
        let eq = py
            .detach(|| static_forward_kinematics(&self.inner, &inputs.h, &inputs.tau_ext, &opts))
            .py()?;
        let d = PyDict::new(py);
        d.set_item("theta", out(py, vec![3], eq.theta.to_vec()))?;
        d.set_item("q", out(py, vec![4], quaternion_wxyz(&eq.q).to_vec()))?;
        d.set_item("tensions", out(py, vec![eq.tensions.len()], eq.tensions))?;
        d.set_item("slack", eq.slack)?;
        d.set_item("residual", eq.residual)?;
        d.set_item("iterations", eq.iterations)?;
        Ok(d)
    }

    /// The open-loop command `h = h_kin + K^-1 t` (m) for reference angles `theta` (rad), eqs.
    /// 1-2 and, with `t_min > 0`, the minimum-pretension stretch of eqs. 9-10: `(N,)` or `(M, N)`.
    #[pyo3(signature = (theta, t_min=0.0))]
    fn open_loop_command<'py>(
        &self,
        py: Python<'py>,
        theta: Floats<'py>,
        t_min: f64,
    ) -> PyResult<Array<'py>> {
        let poses = Poses::read(Some(&theta), None, None)?;
        finite("t_min", t_min)?;
        let m = &self.inner;
        let v = map_poses(py, &poses, |i, _| {
            scenario::open_loop_command(m, poses.angles(i), t_min)
        })?;
        let v = first_error(v, poses.one)?;
        Ok(out(py, poses.shape(&[m.n_tendons()]), v.concat()))
    }

    /// Model exchange: `dy/dt` of `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` at inputs
    /// `h` (m) and `tau_ext` (N.m, F).
    #[pyo3(signature = (y, h, tau_ext=None))]
    fn derivatives<'py>(
        &self,
        py: Python<'py>,
        y: Floats<'py>,
        h: Floats<'py>,
        tau_ext: Option<Floats<'py>>,
    ) -> PyResult<Array<'py>> {
        let y = vector("y", &y, Some(7))?;
        let y: [f64; 7] = std::array::from_fn(|i| y[i]);
        let inputs = self.inputs(&h, tau_ext.as_ref())?;
        Ok(out(
            py,
            vec![7],
            self.inner.derivatives(&y, &inputs).py()?.to_vec(),
        ))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let params = Bound::new(
            py,
            PyParams {
                inner: slf.get().inner.params().clone(),
            },
        )?;
        let ctor = py.get_type::<PyModel>().into_any();
        Ok((ctor, PyTuple::new(py, [params])?))
    }

    fn __repr__(&self) -> String {
        format!("Model(n_tendons={})", self.inner.n_tendons())
    }
}

/// The starting state: angles `theta0` (rad) or a quaternion `q0`, and `omega0` (rad/s, F).
fn start(
    model: &Model,
    theta0: Option<&Floats<'_>>,
    q0: Option<&Floats<'_>>,
    omega0: Option<&Floats<'_>>,
) -> PyResult<State> {
    let omega = vec3("omega0", omega0)?;
    let mut s = model.initial_state([0.0; 3], omega);
    match (theta0, q0) {
        (Some(_), Some(_)) => return Err(bad("give theta0 or q0, not both")),
        (Some(t), None) => s = model.initial_state(array3("theta0", t)?, omega),
        (None, Some(q)) => {
            let v = vector("q0", q, Some(4))?;
            s.q = quaternion_from_wxyz([v[0], v[1], v[2], v[3]])
                .ok_or_else(|| bad("q0 has zero norm: not an orientation"))?;
        }
        (None, None) => {}
    }
    Ok(s)
}

/// A running simulation for the user's own loop: `step(dt, h, tau_ext)` advances it with the
/// inputs held over the step (the FMU's doStep).
#[pyclass(name = "Simulator", module = "tendon_joint")]
pub struct PySimulator {
    model: Model,
    state: State,
    inputs: Inputs,
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (model, theta0=None, omega0=None, *, q0=None))]
    fn new(
        model: &PyModel,
        theta0: Option<Floats<'_>>,
        omega0: Option<Floats<'_>>,
        q0: Option<Floats<'_>>,
    ) -> PyResult<Self> {
        let m = model.inner.clone();
        let state = start(&m, theta0.as_ref(), q0.as_ref(), omega0.as_ref())?;
        let inputs = Inputs::zeros(m.n_tendons());
        Ok(PySimulator {
            model: m,
            state,
            inputs,
        })
    }

    /// Advances by `dt` (s) with actuator positions `h` (m) and external torque `tau_ext` (N.m,
    /// F) held over the step (eq. 7). On error the state is unchanged.
    #[pyo3(signature = (dt, h, tau_ext=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        dt: f64,
        h: Floats<'_>,
        tau_ext: Option<Floats<'_>>,
    ) -> PyResult<()> {
        let inputs = Inputs {
            h: vector("h", &h, Some(self.model.n_tendons()))?,
            tau_ext: vec3("tau_ext", tau_ext.as_ref())?,
        };
        let (model, state) = (&self.model, &mut self.state);
        py.detach(|| model.step(state, dt, &inputs)).py()?;
        self.inputs = inputs;
        Ok(())
    }

    /// Simulation time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.state.time
    }
    /// `[theta1, theta2, theta3]` (rad).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], angles_from_quaternion(&self.state.q).to_vec())
    }
    /// `[w, x, y, z]`, `w >= 0`.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![4], quaternion_wxyz(&self.state.q).to_vec())
    }
    /// Angular velocity in F (rad/s).
    #[getter]
    fn omega<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], self.state.omega.as_slice().to_vec())
    }
    /// Tendon tensions (N) at the state, with the last inputs.
    #[getter]
    fn tensions<'py>(&self, py: Python<'py>) -> Array<'py> {
        let o = self.model.outputs(&self.state, &self.inputs);
        out(py, vec![o.tensions.len()], o.tensions)
    }
    /// Arc lengths L_n (m), eq. 1.
    #[getter]
    fn arc_lengths<'py>(&self, py: Python<'py>) -> Array<'py> {
        let o = self.model.outputs(&self.state, &self.inputs);
        out(py, vec![o.arc_lengths.len()], o.arc_lengths)
    }
    /// `min_n sin(phi_n)`.
    #[getter]
    fn singularity_margin(&self) -> f64 {
        self.model
            .outputs(&self.state, &self.inputs)
            .singularity_margin
    }

    /// Back to time 0 at the given state.
    #[pyo3(signature = (theta0=None, omega0=None, *, q0=None))]
    fn reset(
        &mut self,
        theta0: Option<Floats<'_>>,
        omega0: Option<Floats<'_>>,
        q0: Option<Floats<'_>>,
    ) -> PyResult<()> {
        self.state = start(&self.model, theta0.as_ref(), q0.as_ref(), omega0.as_ref())?;
        self.inputs = Inputs::zeros(self.model.n_tendons());
        Ok(())
    }

    fn __repr__(&self) -> String {
        format!("Simulator(time={})", self.state.time)
    }
}

/// Samples as arrays.
fn samples_dict<'py>(
    py: Python<'py>,
    s: &[Sample],
    reference: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let k = s.len();
    let n = s.first().map_or(0, |x| x.h.len());
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&Sample) -> Vec<f64>| s.iter().flat_map(f).collect::<Vec<f64>>();
    d.set_item("time", out(py, vec![k], col(&|x| vec![x.t])))?;
    if reference {
        d.set_item(
            "theta_ref",
            out(py, vec![k, 3], col(&|x| x.theta_ref.to_vec())),
        )?;
    }
    d.set_item("theta", out(py, vec![k, 3], col(&|x| x.theta.to_vec())))?;
    d.set_item("omega", out(py, vec![k, 3], col(&|x| x.omega.to_vec())))?;
    d.set_item("q", out(py, vec![k, 4], col(&|x| x.q.to_vec())))?;
    d.set_item("t", out(py, vec![k, n], col(&|x| x.tensions.clone())))?;
    d.set_item("L", out(py, vec![k, n], col(&|x| x.arc_lengths.clone())))?;
    d.set_item("h", out(py, vec![k, n], col(&|x| x.h.clone())))?;
    Ok(d)
}

/// The progress callback of a run: stop when the flag is set.
fn until(stop: &AtomicBool) -> impl FnMut(f64) -> ControlFlow<()> + '_ {
    move |_| {
        if stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// A built-in scenario from the arguments of [`simulate`] and [`PySmoothCommand`].
#[allow(clippy::too_many_arguments)]
fn scenario_of(
    scenario: Option<&str>,
    axis: usize,
    amplitude: f64,
    frequency: f64,
    theta: Option<&Floats<'_>>,
    duration: f64,
    dt: f64,
    t_min: f64,
) -> PyResult<Scenario> {
    let reference = match scenario {
        Some("sine") => {
            if !(1..=3).contains(&axis) {
                return Err(bad(format!(
                    "axis = {axis}: must be 1, 2 or 3 (theta1..theta3)"
                )));
            }
            Reference::Sine {
                axis: axis - 1,
                amplitude: finite("amplitude", amplitude)?,
                frequency: finite("frequency", frequency)?,
            }
        }
        Some("step") => Reference::Step {
            theta: array3(
                "theta",
                theta.ok_or_else(|| bad("scenario \"step\" needs theta (rad, 3 values)"))?,
            )?,
        },
        Some(other) => {
            return Err(bad(format!(
                "scenario = {other:?}: must be \"sine\" or \"step\" (or give h)"
            )))
        }
        None => return Err(bad("give a scenario (\"sine\", \"step\") or h")),
    };
    Ok(Scenario {
        reference,
        duration,
        dt,
        t_min: finite("t_min", t_min)?,
    })
}

/// Runs a built-in scenario or an arbitrary `h(t)` (see the stub for every argument).
#[pyfunction]
#[pyo3(signature = (model, scenario="sine", *, h=None, tau_ext=None, axis=1,
    amplitude=20f64.to_radians(), frequency=0.5, theta=None, duration=10.0, dt=1e-3, t_min=0.0,
    theta0=None, omega0=None, smooth=false, sample=0.01))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &PyModel,
    scenario: Option<&str>,
    h: Option<Floats<'py>>,
    tau_ext: Option<Floats<'py>>,
    axis: usize,
    amplitude: f64,
    frequency: f64,
    theta: Option<Floats<'py>>,
    duration: f64,
    dt: f64,
    t_min: f64,
    theta0: Option<Floats<'py>>,
    omega0: Option<Floats<'py>>,
    smooth: bool,
    sample: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let m = &model.inner;
    if let Some(h) = h {
        if smooth {
            return Err(bad(
                "smooth = True runs a scenario's command; with h the inputs are held",
            ));
        }
        let n = m.n_tendons();
        let (hv, k, one) = rows("h", &h, n)?;
        if one || k < 2 {
            return Err(bad(format!(
                "h must have shape (K + 1, {n}) with K >= 1 steps; got {k} row(s)"
            )));
        }
        let taus: Vec<Vec3> = match &tau_ext {
            None => vec![Vec3::zeros(); k],
            Some(t) => {
                let (tv, kt, one) = rows("tau_ext", t, 3)?;
                if one {
                    vec![Vec3::from_column_slice(&tv); k]
                } else if kt == k {
                    tv.chunks_exact(3).map(Vec3::from_column_slice).collect()
                } else {
                    return Err(bad(format!(
                        "tau_ext must have shape (3,) or ({k}, 3) like h; got {kt} rows"
                    )));
                }
            }
        };
        let inputs: Vec<Inputs> = hv
            .chunks_exact(n)
            .zip(taus)
            .map(|(h, tau_ext)| Inputs {
                h: h.to_vec(),
                tau_ext,
            })
            .collect();
        let s0 = start(m, theta0.as_ref(), None, omega0.as_ref())?;
        let samples = interruptible(py, |stop| {
            scenario::run_inputs(m, s0, dt, &inputs, until(stop))
        })?
        .py()?;
        return samples_dict(py, &samples, false);
    }
    if tau_ext.is_some() || theta0.is_some() || omega0.is_some() {
        return Err(bad(
            "tau_ext, theta0 and omega0 go with h: a scenario starts from rest at its reference",
        ));
    }
    let sc = scenario_of(
        scenario,
        axis,
        amplitude,
        frequency,
        theta.as_ref(),
        duration,
        dt,
        t_min,
    )?;
    let samples = interruptible(py, |stop| {
        if smooth {
            scenario::run_smooth_until(m, &sc, sample, until(stop))
        } else {
            scenario::run_until(m, &sc, until(stop))
        }
    })?
    .py()?;
    samples_dict(py, &samples, true)
}

/// A scenario's open-loop command (eqs. 1-2, 9-10) as a smooth C1 signal, computed once: the
/// command of `simulate(..., smooth=True)`, to run on many models (`run`) without computing it
/// again, as `tendon-joint bench` times the integrator alone.
#[pyclass(name = "SmoothCommand", module = "tendon_joint", frozen)]
pub struct PySmoothCommand {
    scenario: Scenario,
    command: tj::HermiteInput,
}

#[pymethods]
impl PySmoothCommand {
    #[new]
    #[pyo3(signature = (model, scenario="sine", *, axis=1, amplitude=20f64.to_radians(),
        frequency=0.5, theta=None, duration=10.0, dt=1e-3, t_min=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &PyModel,
        scenario: Option<&str>,
        axis: usize,
        amplitude: f64,
        frequency: f64,
        theta: Option<Floats<'_>>,
        duration: f64,
        dt: f64,
        t_min: f64,
    ) -> PyResult<Self> {
        let sc = scenario_of(
            scenario,
            axis,
            amplitude,
            frequency,
            theta.as_ref(),
            duration,
            dt,
            t_min,
        )?;
        let m = &model.inner;
        let command = interruptible(py, |_| scenario::smooth_command(m, &sc))?.py()?;
        Ok(PySmoothCommand {
            scenario: sc,
            command,
        })
    }

    /// The run of `model` under this command, sampled every `sample` s: the arrays of
    /// `simulate(model, ..., smooth=True, sample=sample)`, bit for bit.
    #[pyo3(signature = (model, sample=0.01))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        model: &PyModel,
        sample: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = &model.inner;
        let samples = interruptible(py, |stop| {
            scenario::run_smooth_command_until(
                m,
                &self.scenario,
                &self.command,
                sample,
                until(stop),
            )
        })?
        .py()?;
        samples_dict(py, &samples, true)
    }

    /// `h(t)` (m), `(N,)`, or `(M, N)` for M times.
    fn h<'py>(&self, py: Python<'py>, t: Floats<'py>) -> PyResult<Array<'py>> {
        let (times, shape) = values("t", &t)?;
        let n = self.command.width();
        let mut v = vec![0.0; times.len() * n];
        // `values` has rejected non-finite times, naming the index
        for (&ti, row) in times.iter().zip(v.chunks_exact_mut(n)) {
            tj::InputSignal::h(&self.command, ti, row);
        }
        let mut out_shape = shape;
        out_shape.push(n);
        Ok(out(py, out_shape, v))
    }

    /// The scenario's duration (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.scenario.duration
    }

    fn __repr__(&self) -> String {
        format!(
            "SmoothCommand(duration={}, dt={}, t_min={}, n_tendons={})",
            self.scenario.duration,
            self.scenario.dt,
            self.scenario.t_min,
            self.command.width()
        )
    }
}
