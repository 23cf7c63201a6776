//! Design-time analysis: the force-closure workspace (arrays to plot), layout optimisation,
//! sensitivity to layout errors and its seeded Monte Carlo (the unit of work of the Dask sweep).
//! Every call runs with the GIL released and stops on Ctrl-C.

use crate::arrays::{finite, interruptible, out, out_bool, vec3, Floats};
use crate::errors::{bad, IntoPyResult};
use crate::layout::PyLayout;
use crate::model::PyModel;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::f64::consts::PI;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use tj::analysis::optimize::{evaluate, optimize, Evaluation, OptimizeOptions};
use tj::analysis::sensitivity::{analyse, MonteCarlo, SensitivityOptions};
use tj::analysis::workspace::{
    monte_carlo_fraction, tilt_cone as tj_tilt_cone, tilt_maps as tj_tilt_maps, ConeOptions,
    TensionBounds, WorkspaceGrid,
};
use tj::analysis::Stoppable;
use tj::scenario::{Reference, Scenario};

/// The progress callback of an analysis: stop when the flag is set.
fn until(stop: &AtomicBool) -> Stoppable<impl Fn(u64) -> ControlFlow<()> + Sync + '_> {
    Stoppable(move |_| {
        if stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
}

/// Tension limits and the load they must carry: a pose counts as wrench-feasible when tensions in
/// `[t_min, t_max]` (N) balance `load` (N.m, F) plus gravity on the link.
#[pyclass(
    name = "TensionBounds",
    module = "tendon_joint",
    frozen,
    from_py_object
)]
#[derive(Clone)]
pub struct PyTensionBounds {
    inner: TensionBounds,
}

#[pymethods]
impl PyTensionBounds {
    #[new]
    #[pyo3(signature = (t_min, t_max, load=None, *, link_mass=0.0, com=None, gravity=None))]
    fn new(
        t_min: f64,
        t_max: f64,
        load: Option<Floats<'_>>,
        link_mass: f64,
        com: Option<Floats<'_>>,
        gravity: Option<Floats<'_>>,
    ) -> PyResult<Self> {
        let inner = TensionBounds {
            t_min,
            t_max,
            load: vec3("load", load.as_ref())?,
            link_mass,
            com: vec3("com", com.as_ref())?,
            gravity: vec3("gravity", gravity.as_ref())?,
        };
        inner.validate().py()?;
        Ok(PyTensionBounds { inner })
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let b = &slf.get().inner;
        let kw = PyDict::new(py);
        kw.set_item("link_mass", b.link_mass)?;
        kw.set_item("com", b.com.as_slice().to_vec())?;
        kw.set_item("gravity", b.gravity.as_slice().to_vec())?;
        let partial = py.import("functools")?.getattr("partial")?;
        let f = partial.call((py.get_type::<PyTensionBounds>(),), Some(&kw))?;
        let args = (b.t_min, b.t_max, b.load.as_slice().to_vec()).into_pyobject(py)?;
        Ok((f, args))
    }
}

fn bounds(b: &Option<PyTensionBounds>) -> Option<&TensionBounds> {
    b.as_ref().map(|b| &b.inner)
}

/// The force-closure workspace on a `grid^3` rotation-vector grid (section II.C, eq. 8).
#[pyfunction]
#[pyo3(signature = (layout, grid=61, max_tilt=PI / 2.0, tension_bounds=None))]
pub fn workspace_grid<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    grid: usize,
    max_tilt: f64,
    tension_bounds: Option<PyTensionBounds>,
) -> PyResult<Bound<'py, PyDict>> {
    let l = &layout.inner;
    let b = bounds(&tension_bounds);
    let g = interruptible(py, |stop| {
        WorkspaceGrid::sample(l, grid, max_tilt, b, &until(stop))
    })?
    .py()?;
    let n = g.size();
    let mut sampled = Vec::with_capacity(n * n * n);
    let mut feasible = Vec::with_capacity(n * n * n);
    let mut connected = Vec::with_capacity(n * n * n);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let (s, f, c) = g.cell(i, j, k);
                sampled.push(s);
                feasible.push(f);
                connected.push(c);
            }
        }
    }
    let axis: Vec<f64> = (0..n).map(|i| g.rotation_vector(i, 0, 0).x).collect();
    let v = g.volumes();
    let d = PyDict::new(py);
    d.set_item("axis", out(py, vec![n], axis))?;
    d.set_item("sampled", out_bool(py, vec![n, n, n], sampled))?;
    d.set_item("feasible", out_bool(py, vec![n, n, n], feasible))?;
    d.set_item("connected", out_bool(py, vec![n, n, n], connected))?;
    let vol = PyDict::new(py);
    vol.set_item("grid", v.grid)?;
    vol.set_item("samples", v.samples)?;
    vol.set_item("feasible_samples", v.feasible_samples)?;
    vol.set_item("connected_samples", v.connected_samples)?;
    vol.set_item("feasible_fraction", v.feasible_fraction)?;
    vol.set_item("connected_fraction", v.connected_fraction)?;
    vol.set_item("home_feasible", v.home_feasible)?;
    vol.set_item("max_tilt", v.max_tilt)?;
    vol.set_item("available_fraction", v.available_fraction)?;
    d.set_item("volumes", vol)?;
    Ok(d)
}

/// Tilt maps, one per roll band: the fraction of rolls of the band in the workspace over the tilt
/// plane (NaN outside the disc of radius `extent`).
#[pyfunction]
#[pyo3(signature = (layout, bands=vec![(-20f64.to_radians(), 20f64.to_radians())], extent=PI / 2.0,
    cells=91, rolls_per_band=5, tension_bounds=None))]
pub fn tilt_maps<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    bands: Vec<(f64, f64)>,
    extent: f64,
    cells: usize,
    rolls_per_band: usize,
    tension_bounds: Option<PyTensionBounds>,
) -> PyResult<Bound<'py, PyDict>> {
    let l = &layout.inner;
    let b = bounds(&tension_bounds);
    if rolls_per_band > 10_000 || bands.len() > 1000 {
        return Err(bad("at most 1000 bands and 10000 rolls per band"));
    }
    let maps = interruptible(py, |stop| {
        tj_tilt_maps(l, &bands, extent, cells, rolls_per_band, b, &until(stop))
    })?
    .py()?;
    let c = maps.cells;
    let d = PyDict::new(py);
    let step = 2.0 * maps.extent / c as f64;
    let centres: Vec<f64> = (0..c)
        .map(|i| -maps.extent + (i as f64 + 0.5) * step)
        .collect();
    d.set_item("extent", maps.extent)?;
    d.set_item("centres", out(py, vec![c], centres))?;
    d.set_item(
        "bands",
        out(
            py,
            vec![maps.bands.len(), 2],
            maps.bands.iter().flat_map(|b| [b.0, b.1]).collect(),
        ),
    )?;
    d.set_item(
        "values",
        out(py, vec![maps.values.len(), c, c], maps.values.concat()),
    )?;
    Ok(d)
}

/// The largest tilt cone (rad) around home over roll in `[-roll, roll]`, or None.
#[pyfunction]
#[pyo3(signature = (layout, roll=20f64.to_radians(), *, roll_samples=9, azimuths=72,
    tilt_step=0.25f64.to_radians(), max_tilt=PI, tension_bounds=None))]
#[allow(clippy::too_many_arguments)]
pub fn tilt_cone(
    py: Python<'_>,
    layout: &PyLayout,
    roll: f64,
    roll_samples: usize,
    azimuths: usize,
    tilt_step: f64,
    max_tilt: f64,
    tension_bounds: Option<PyTensionBounds>,
) -> PyResult<Option<f64>> {
    let opts = ConeOptions {
        roll,
        roll_samples: roll_samples.min(100_000),
        azimuths: azimuths.min(100_000),
        tilt_step,
        max_tilt,
    };
    let l = &layout.inner;
    let b = bounds(&tension_bounds);
    interruptible(py, |_| tj_tilt_cone(l, &opts, b))?.py()
}

/// An independent Monte Carlo estimate of the workspace fraction of SO(3): (fraction, standard
/// error).
#[pyfunction]
#[pyo3(signature = (layout, samples=1_000_000, seed=1, tension_bounds=None))]
pub fn workspace_fraction_monte_carlo(
    py: Python<'_>,
    layout: &PyLayout,
    samples: usize,
    seed: u64,
    tension_bounds: Option<PyTensionBounds>,
) -> PyResult<(f64, f64)> {
    if samples == 0 || samples > 1_000_000_000 {
        return Err(bad(format!("samples = {samples}: must be in 1..=1e9")));
    }
    let l = &layout.inner;
    let b = bounds(&tension_bounds);
    interruptible(py, |_| monte_carlo_fraction(l, samples, seed, b))
}

fn evaluation<'py>(py: Python<'py>, e: &Evaluation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("objective", e.objective)?;
    d.set_item("closure_margin_home", e.closure_margin_home)?;
    d.set_item("singularity_margin_home", e.singularity_margin_home)?;
    d.set_item("tension_ratio_home", e.tension_ratio_home)?;
    d.set_item("feasible", e.feasible)?;
    d.set_item("violations", e.violations.clone())?;
    Ok(d)
}

/// The options of the layout search, from keyword arguments (angles in rad).
#[allow(clippy::too_many_arguments)]
fn optimize_options(
    generations: usize,
    population: usize,
    grid: usize,
    seed: u64,
    min_singularity_margin: f64,
    max_tension_ratio: f64,
    origin_polar: (f64, f64),
    insertion_polar: (f64, f64),
    initial_step: f64,
    max_tilt: f64,
    workspace_singularity_margin: f64,
    workspace_closure_margin: f64,
) -> PyResult<OptimizeOptions> {
    let o = OptimizeOptions {
        generations,
        population,
        grid,
        seed,
        min_singularity_margin,
        max_tension_ratio,
        origin_polar,
        insertion_polar,
        initial_step,
        max_tilt,
        workspace_singularity_margin,
        workspace_closure_margin,
    };
    o.validate().py()?;
    Ok(o)
}

/// One evaluation of the layout search's objective (the unit of a grid of designs).
// each argument is one of the Python function's keyword arguments
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (layout, *, grid=41, min_singularity_margin=0.25, max_tension_ratio=3.0,
    max_tilt=PI / 2.0, workspace_singularity_margin=0.1, workspace_closure_margin=0.05))]
pub fn evaluate_layout<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    grid: usize,
    min_singularity_margin: f64,
    max_tension_ratio: f64,
    max_tilt: f64,
    workspace_singularity_margin: f64,
    workspace_closure_margin: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = OptimizeOptions::default();
    let opts = optimize_options(
        1,
        1,
        grid,
        1,
        min_singularity_margin,
        max_tension_ratio,
        d.origin_polar,
        d.insertion_polar,
        d.initial_step,
        max_tilt,
        workspace_singularity_margin,
        workspace_closure_margin,
    )?;
    let l = &layout.inner;
    let e = interruptible(py, |_| evaluate(l, &opts))?;
    evaluation(py, &e)
}

/// The seeded layout search (see the stub).
#[pyfunction]
#[pyo3(signature = (start, *, generations=200, population=16, grid=41, seed=1,
    min_singularity_margin=0.25, max_tension_ratio=3.0,
    origin_polar=(92f64.to_radians(), 170f64.to_radians()),
    insertion_polar=(10f64.to_radians(), 88f64.to_radians()), initial_step=5f64.to_radians(),
    max_tilt=PI / 2.0, workspace_singularity_margin=0.1, workspace_closure_margin=0.05))]
#[allow(clippy::too_many_arguments)]
pub fn optimize_layout<'py>(
    py: Python<'py>,
    start: &PyLayout,
    generations: usize,
    population: usize,
    grid: usize,
    seed: u64,
    min_singularity_margin: f64,
    max_tension_ratio: f64,
    origin_polar: (f64, f64),
    insertion_polar: (f64, f64),
    initial_step: f64,
    max_tilt: f64,
    workspace_singularity_margin: f64,
    workspace_closure_margin: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = optimize_options(
        generations,
        population,
        grid,
        seed,
        min_singularity_margin,
        max_tension_ratio,
        origin_polar,
        insertion_polar,
        initial_step,
        max_tilt,
        workspace_singularity_margin,
        workspace_closure_margin,
    )?;
    let l = &start.inner;
    let r = interruptible(py, |stop| optimize(l, &opts, &until(stop)))?.py()?;
    let d = PyDict::new(py);
    d.set_item("best", PyLayout { inner: r.best })?;
    d.set_item("best_eval", evaluation(py, &r.best_eval)?)?;
    d.set_item("start_eval", evaluation(py, &r.start_eval)?)?;
    d.set_item("history", out(py, vec![r.history.len()], r.history))?;
    d.set_item("evaluations", r.evaluations)?;
    d.set_item("invalid", r.invalid)?;
    Ok(d)
}

/// The open-loop sine of the sensitivity runs.
fn sine(
    axis: usize,
    amplitude: f64,
    frequency: f64,
    duration: f64,
    dt: f64,
    t_min: f64,
) -> PyResult<Scenario> {
    if !(1..=3).contains(&axis) {
        return Err(bad(format!(
            "axis = {axis}: must be 1, 2 or 3 (theta1..theta3)"
        )));
    }
    Ok(Scenario {
        reference: Reference::Sine {
            axis: axis - 1,
            amplitude: finite("amplitude", amplitude)?,
            frequency: finite("frequency", frequency)?,
        },
        duration,
        dt,
        t_min,
    })
}

/// The worst-direction sensitivity of the open-loop trajectory to each displaced point.
#[pyfunction]
#[pyo3(signature = (model, error=1e-3, *, duration=10.0, dt=1e-3, t_min=5.0, axis=1,
    amplitude=20f64.to_radians(), frequency=0.5, directions=8, refine=6, t_max=100.0))]
#[allow(clippy::too_many_arguments)]
pub fn sensitivity<'py>(
    py: Python<'py>,
    model: &PyModel,
    error: f64,
    duration: f64,
    dt: f64,
    t_min: f64,
    axis: usize,
    amplitude: f64,
    frequency: f64,
    directions: usize,
    refine: usize,
    t_max: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let opts = SensitivityOptions {
        error,
        scenario: sine(axis, amplitude, frequency, duration, dt, t_min)?,
        directions,
        refine,
        t_max,
    };
    let m = &model.inner;
    let rep = interruptible(py, |stop| analyse(m, &opts, &until(stop)))?.py()?;
    let text = serde_json::to_string(&rep).map_err(|e| bad(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A Monte Carlo over layout errors: `sample(seeds)` runs one perturbed plant per seed.
#[pyclass(name = "SensitivityMonteCarlo", module = "tendon_joint", frozen)]
pub struct PyMonteCarlo {
    model: PyModel,
    mc: MonteCarlo,
}

#[pymethods]
impl PyMonteCarlo {
    #[new]
    #[pyo3(signature = (model, error=1e-3, *, duration=10.0, dt=1e-3, t_min=5.0, axis=1,
        amplitude=20f64.to_radians(), frequency=0.5))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: PyModel,
        error: f64,
        duration: f64,
        dt: f64,
        t_min: f64,
        axis: usize,
        amplitude: f64,
        frequency: f64,
    ) -> PyResult<Self> {
        let opts = SensitivityOptions {
            error,
            scenario: sine(axis, amplitude, frequency, duration, dt, t_min)?,
            ..Default::default()
        };
        let m = &model.inner;
        let mc = interruptible(py, |_| MonteCarlo::new(m, &opts))?.py()?;
        Ok(PyMonteCarlo { model, mc })
    }

    /// One perturbed plant per seed (uint64), in order, on all cores: arrays `seed`,
    /// `max_error_rad`, `rms_error_rad`, `min_tension`, `max_tension`.
    fn sample<'py>(&self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Bound<'py, PyDict>> {
        use rayon::prelude::*;
        let mc = &self.mc;
        let results = interruptible(py, |stop| {
            seeds
                .par_iter()
                .map(|&s| {
                    if stop.load(Ordering::Relaxed) {
                        Err(tj::analysis::AnalysisError::Cancelled)
                    } else {
                        mc.sample(s)
                    }
                })
                .collect::<Result<Vec<_>, _>>()
        })?
        .py()?;
        let k = results.len();
        let d = PyDict::new(py);
        d.set_item("seed", numpy::PyArray1::from_vec(py, seeds))?;
        let col = |f: &dyn Fn(&tj::analysis::sensitivity::MonteCarloSample) -> f64| {
            out(py, vec![k], results.iter().map(f).collect())
        };
        d.set_item("max_error_rad", col(&|r| r.max_error_rad))?;
        d.set_item("rms_error_rad", col(&|r| r.rms_error_rad))?;
        d.set_item("min_tension", col(&|r| r.min_tension))?;
        d.set_item("max_tension", col(&|r| r.max_tension))?;
        Ok(d)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.get();
        let o = me.mc.options();
        let sc = &o.scenario;
        let Reference::Sine {
            axis,
            amplitude,
            frequency,
        } = sc.reference
        else {
            return Err(bad("only sine scenarios are pickled"));
        };
        let kw = PyDict::new(py);
        kw.set_item("duration", sc.duration)?;
        kw.set_item("dt", sc.dt)?;
        kw.set_item("t_min", sc.t_min)?;
        kw.set_item("axis", axis + 1)?;
        kw.set_item("amplitude", amplitude)?;
        kw.set_item("frequency", frequency)?;
        let partial = py.import("functools")?.getattr("partial")?;
        let f = partial.call((py.get_type::<PyMonteCarlo>(),), Some(&kw))?;
        let args = (me.model.clone(), o.error).into_pyobject(py)?;
        Ok((f, args))
    }
}

/// Registers the analysis functions and classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTensionBounds>()?;
    m.add_class::<PyMonteCarlo>()?;
    m.add_function(wrap_pyfunction!(workspace_grid, m)?)?;
    m.add_function(wrap_pyfunction!(tilt_maps, m)?)?;
    m.add_function(wrap_pyfunction!(tilt_cone, m)?)?;
    m.add_function(wrap_pyfunction!(workspace_fraction_monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_layout, m)?)?;
    m.add_function(wrap_pyfunction!(optimize_layout, m)?)?;
    m.add_function(wrap_pyfunction!(sensitivity, m)?)?;
    Ok(())
}
