//! The paper's controllers (open loop with pretension, eqs. 1-2 and 9-10; load compensation,
//! eq. 11; the visual servo, eq. 12) and the seeded optical-tracker model.

use crate::arrays::{array3, finite, interruptible, out, vec3, vector, Floats};
use crate::errors::{bad, IntoPyResult};
use crate::layout::PyLayout;
use crate::model::PyModel;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tj::control::{
    run_visual_servo as tj_run_visual_servo, Command, Distribution, LoadCompensation, Measurement,
    OpenLoop, OpticalTracker, ServoGains, TrackerSpec, VisualServo,
};
use tj::geometry::rotation::{quaternion_from_wxyz, quaternion_wxyz, rotation_from_angles};

type Array<'py> = Bound<'py, PyArrayDyn<f64>>;

fn command<'py>(py: Python<'py>, c: Command) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = c.h.len();
    d.set_item("h", out(py, vec![n], c.h))?;
    d.set_item("h_kin", out(py, vec![n], c.h_kin))?;
    d.set_item("tensions", out(py, vec![n], c.tensions))?;
    Ok(d)
}

/// The open-loop controller `theta_ref -> h = h_kin + K^-1 t` (eqs. 1-2, 9-10).
#[pyclass(name = "OpenLoop", module = "tendon_joint", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyOpenLoop {
    inner: OpenLoop,
}

#[pymethods]
impl PyOpenLoop {
    /// `t_max = None`: the paper's minimum pretension (smallest tension exactly `t_min`); a
    /// number: the bounded, minimal-norm distribution with `t_min <= t <= t_max` (N).
    #[new]
    #[pyo3(signature = (t_min=0.0, t_max=None))]
    fn new(t_min: f64, t_max: Option<f64>) -> PyResult<Self> {
        let d = match t_max {
            None => Distribution::MinPretension,
            Some(t_max) => Distribution::Bounded { t_max },
        };
        Ok(PyOpenLoop {
            inner: OpenLoop::new(t_min, d).py()?,
        })
    }

    #[getter]
    fn t_min(&self) -> f64 {
        self.inner.t_min()
    }

    #[getter]
    fn t_max(&self) -> Option<f64> {
        match self.inner.distribution() {
            Distribution::MinPretension => None,
            Distribution::Bounded { t_max } => Some(t_max),
        }
    }

    /// Tensions (N) with `A(R) t + load = 0` at angles `theta` (rad).
    #[pyo3(signature = (layout, theta, load=None))]
    fn tensions<'py>(
        &self,
        py: Python<'py>,
        layout: &PyLayout,
        theta: Floats<'py>,
        load: Option<Floats<'py>>,
    ) -> PyResult<Array<'py>> {
        let th = array3("theta", &theta)?;
        let load = vec3("load", load.as_ref())?;
        let t = self
            .inner
            .tensions(&layout.inner, &rotation_from_angles(th), &load)
            .py()?;
        Ok(out(py, vec![t.len()], t))
    }

    /// The command for reference angles `theta_ref` (rad) balancing `load` (N.m, F): a dict of
    /// `h`, `h_kin` (m) and `tensions` (N).
    #[pyo3(signature = (model, theta_ref, load=None))]
    fn command<'py>(
        &self,
        py: Python<'py>,
        model: &PyModel,
        theta_ref: Floats<'py>,
        load: Option<Floats<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let th = array3("theta_ref", &theta_ref)?;
        let load = vec3("load", load.as_ref())?;
        command(py, self.inner.command(&model.inner, th, &load).py()?)
    }
}

/// Load compensation (eq. 11): the open loop refined by observed tensions, gain `0 <= kg < 1`.
#[pyclass(name = "LoadCompensation", module = "tendon_joint", frozen)]
pub struct PyLoadCompensation {
    inner: LoadCompensation,
}

#[pymethods]
impl PyLoadCompensation {
    #[new]
    #[pyo3(signature = (open_loop, kg))]
    fn new(open_loop: &PyOpenLoop, kg: f64) -> PyResult<Self> {
        Ok(PyLoadCompensation {
            inner: LoadCompensation::new(open_loop.inner, kg).py()?,
        })
    }

    #[getter]
    fn kg(&self) -> f64 {
        self.inner.kg()
    }

    /// The command for `theta_ref` (rad) given the observed tensions `t_obs` (N).
    fn command<'py>(
        &self,
        py: Python<'py>,
        model: &PyModel,
        theta_ref: Floats<'py>,
        t_obs: Floats<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let th = array3("theta_ref", &theta_ref)?;
        let t = vector("t_obs", &t_obs, Some(model.inner.n_tendons()))?;
        command(py, self.inner.command(&model.inner, th, &t).py()?)
    }
}

/// The visual servo (eq. 12): a PI loop in tendon space from measured orientations.
#[pyclass(name = "VisualServo", module = "tendon_joint")]
#[derive(Clone)]
pub struct PyVisualServo {
    inner: VisualServo,
}

#[pymethods]
impl PyVisualServo {
    /// The paper's gains unless given; `sample_period` (s) defaults to the tracker's frame period.
    #[new]
    #[pyo3(signature = (n_tendons=4, open_loop=None, *, kp=None, ki_neg=None, ki_pos=None,
        integral_min=None, integral_max=None, sample_period=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_tendons: usize,
        open_loop: Option<PyOpenLoop>,
        kp: Option<f64>,
        ki_neg: Option<f64>,
        ki_pos: Option<f64>,
        integral_min: Option<f64>,
        integral_max: Option<f64>,
        sample_period: Option<f64>,
    ) -> PyResult<Self> {
        let p = ServoGains::paper();
        let gains = ServoGains {
            kp: kp.unwrap_or(p.kp),
            ki_neg: ki_neg.unwrap_or(p.ki_neg),
            ki_pos: ki_pos.unwrap_or(p.ki_pos),
            integral_min: integral_min.unwrap_or(p.integral_min),
            integral_max: integral_max.unwrap_or(p.integral_max),
            sample_period: sample_period.unwrap_or(p.sample_period),
        };
        let ol = match open_loop {
            Some(o) => o.inner,
            None => OpenLoop::new(0.0, Distribution::MinPretension).py()?,
        };
        if n_tendons > 1000 {
            return Err(bad(format!("n_tendons = {n_tendons}: at most 1000")));
        }
        Ok(PyVisualServo {
            inner: VisualServo::new(gains, ol, n_tendons).py()?,
        })
    }

    /// One frame: the measured orientation `q_vis` (`[w, x, y, z]`) against the reference angles
    /// `theta_ref` (rad); returns the correction `h_t` (m).
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        model: &PyModel,
        theta_ref: Floats<'py>,
        q_vis: Floats<'py>,
    ) -> PyResult<Array<'py>> {
        let th = array3("theta_ref", &theta_ref)?;
        let q = vector("q_vis", &q_vis, Some(4))?;
        let q = quaternion_from_wxyz([q[0], q[1], q[2], q[3]])
            .ok_or_else(|| bad("q_vis has zero norm: not an orientation"))?;
        let c = self.inner.update(&model.inner, th, &q).py()?.to_vec();
        Ok(out(py, vec![c.len()], c))
    }

    /// The command `h` (m): the open-loop command of `theta_ref` plus the held correction.
    fn command<'py>(
        &self,
        py: Python<'py>,
        model: &PyModel,
        theta_ref: Floats<'py>,
    ) -> PyResult<Array<'py>> {
        let th = array3("theta_ref", &theta_ref)?;
        let h = self.inner.command(&model.inner, th).py()?;
        Ok(out(py, vec![h.len()], h))
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The integral state I (m s), per tendon.
    #[getter]
    fn integral<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(
            py,
            vec![self.inner.integral().len()],
            self.inner.integral().to_vec(),
        )
    }

    /// The correction h_t (m), per tendon.
    #[getter]
    fn correction<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(
            py,
            vec![self.inner.correction().len()],
            self.inner.correction().to_vec(),
        )
    }

    /// Which integrators were held at their limit in the last update.
    #[getter]
    fn saturated(&self) -> Vec<bool> {
        self.inner.saturated().to_vec()
    }
}

fn measurement<'py>(py: Python<'py>, m: &Measurement) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seq", m.seq)?;
    d.set_item("t_capture", m.t_capture)?;
    d.set_item("t_available", m.t_available)?;
    d.set_item("theta", out(py, vec![3], m.theta.to_vec()))?;
    d.set_item("q", out(py, vec![4], quaternion_wxyz(&m.q).to_vec()))?;
    Ok(d)
}

/// The seeded optical tracker: noisy angles at a frame rate, delivered after a latency.
#[pyclass(name = "OpticalTracker", module = "tendon_joint")]
#[derive(Clone)]
pub struct PyOpticalTracker {
    inner: OpticalTracker,
}

#[pymethods]
impl PyOpticalTracker {
    /// The paper's tracker unless given (rate Hz, latency s, position_error m, lever arms m).
    #[new]
    #[pyo3(signature = (seed=0, *, rate=None, latency=None, position_error=None,
        roll_lever_arm=None, tilt_lever_arm=None, coverage=None))]
    fn new(
        seed: u64,
        rate: Option<f64>,
        latency: Option<f64>,
        position_error: Option<f64>,
        roll_lever_arm: Option<f64>,
        tilt_lever_arm: Option<f64>,
        coverage: Option<f64>,
    ) -> PyResult<Self> {
        let p = TrackerSpec::paper();
        let spec = TrackerSpec {
            rate: rate.unwrap_or(p.rate),
            latency: latency.unwrap_or(p.latency),
            position_error: position_error.unwrap_or(p.position_error),
            roll_lever_arm: roll_lever_arm.unwrap_or(p.roll_lever_arm),
            tilt_lever_arm: tilt_lever_arm.unwrap_or(p.tilt_lever_arm),
            coverage: coverage.unwrap_or(p.coverage),
        };
        Ok(PyOpticalTracker {
            inner: OpticalTracker::new(spec, seed).py()?,
        })
    }

    /// The noise standard deviations of `[theta1, theta2, theta3]` (rad).
    #[getter]
    fn sigmas<'py>(&self, py: Python<'py>) -> Array<'py> {
        out(py, vec![3], self.inner.spec().angle_sigmas().to_vec())
    }

    /// When the next frame is due (s).
    #[getter]
    fn next_capture_time(&self) -> f64 {
        self.inner.next_capture_time()
    }

    /// Captures a frame of the true orientation `q_true` at `time` (s) if one is due.
    fn capture(&mut self, time: f64, q_true: Floats<'_>) -> PyResult<bool> {
        let q = vector("q_true", &q_true, Some(4))?;
        let q = quaternion_from_wxyz([q[0], q[1], q[2], q[3]])
            .ok_or_else(|| bad("q_true has zero norm: not an orientation"))?;
        self.inner.capture(time, &q).py()
    }

    /// The frames available at `time` (s): dicts of seq, t_capture, t_available, theta, q.
    fn deliver<'py>(&mut self, py: Python<'py>, time: f64) -> PyResult<Vec<Bound<'py, PyDict>>> {
        finite("time", time)?;
        self.inner
            .deliver(time)
            .iter()
            .map(|m| measurement(py, m))
            .collect()
    }
}

/// The visual servo, tracker and plant together (section II.E), on a constant reference or
/// the paper's sine; returns arrays.
#[pyfunction]
#[pyo3(signature = (plant, controller, servo, tracker, *, theta_ref=None, axis=1,
    amplitude=20f64.to_radians(), frequency=0.5, servo_on=true, dt=1e-3, duration=10.0))]
#[allow(clippy::too_many_arguments)]
pub fn run_visual_servo<'py>(
    py: Python<'py>,
    plant: &PyModel,
    controller: &PyModel,
    servo: &mut PyVisualServo,
    tracker: &mut PyOpticalTracker,
    theta_ref: Option<Floats<'py>>,
    axis: usize,
    amplitude: f64,
    frequency: f64,
    servo_on: bool,
    dt: f64,
    duration: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let constant = theta_ref
        .as_ref()
        .map(|t| array3("theta_ref", t))
        .transpose()?;
    if !(1..=3).contains(&axis) {
        return Err(bad(format!("axis = {axis}: must be 1, 2 or 3")));
    }
    finite("amplitude", amplitude)?;
    finite("frequency", frequency)?;
    if (duration / dt).is_finite() && duration / dt > 1e7 {
        return Err(bad("duration / dt: at most 1e7 steps"));
    }
    let reference = move |t: f64| -> [f64; 3] {
        constant.unwrap_or_else(|| {
            let mut th = [0.0; 3];
            th[axis - 1] = amplitude * (2.0 * std::f64::consts::PI * frequency * t).sin();
            th
        })
    };
    let (p, c) = (&plant.inner, &controller.inner);
    let (s, tr) = (&mut servo.inner, &mut tracker.inner);
    let samples = interruptible(py, |_| {
        tj_run_visual_servo(p, c, &reference, s, tr, servo_on, dt, duration)
    })?
    .py()?;
    let k = samples.len();
    let n = samples.first().map_or(0, |x| x.h.len());
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&tj::control::LoopSample) -> Vec<f64>| {
        samples.iter().flat_map(f).collect::<Vec<f64>>()
    };
    d.set_item("time", out(py, vec![k], col(&|x| vec![x.t])))?;
    d.set_item(
        "theta_ref",
        out(py, vec![k, 3], col(&|x| x.theta_ref.to_vec())),
    )?;
    d.set_item("theta", out(py, vec![k, 3], col(&|x| x.theta.to_vec())))?;
    // before the first frame arrives there is no measurement: NaN, documented in the stub
    d.set_item(
        "theta_meas",
        out(
            py,
            vec![k, 3],
            col(&|x| x.theta_meas.map_or(vec![f64::NAN; 3], |m| m.to_vec())),
        ),
    )?;
    d.set_item("error", out(py, vec![k], col(&|x| vec![x.error])))?;
    d.set_item("h", out(py, vec![k, n], col(&|x| x.h.clone())))?;
    d.set_item("t", out(py, vec![k, n], col(&|x| x.tensions.clone())))?;
    Ok(d)
}

/// Registers the controllers.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOpenLoop>()?;
    m.add_class::<PyLoadCompensation>()?;
    m.add_class::<PyVisualServo>()?;
    m.add_class::<PyOpticalTracker>()?;
    m.add_function(wrap_pyfunction!(run_visual_servo, m)?)?;
    Ok(())
}
