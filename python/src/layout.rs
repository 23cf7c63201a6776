//! `Layout`: the tendon geometry (r, O_n in F, I_n in M, m), validated by the library.

use crate::arrays::{finite, out, values, Floats};
use crate::errors::{bad, IntoPyResult};
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::path::PathBuf;
use tj::{Layout, Vec3};

/// A validated tendon layout (immutable). See the module docstring for units and frames.
#[pyclass(name = "Layout", module = "tendon_joint", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyLayout {
    pub inner: Layout,
}

/// `(N, 3)` points of a named argument.
fn points(name: &str, a: &Floats<'_>) -> PyResult<Vec<Vec3>> {
    let (v, shape) = values(name, a)?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(bad(format!("{name} must have shape (N, 3); got {shape:?}")));
    }
    Ok(v.chunks_exact(3).map(Vec3::from_column_slice).collect())
}

#[pymethods]
impl PyLayout {
    #[new]
    fn new(radius: f64, origins: Floats<'_>, insertions: Floats<'_>) -> PyResult<Self> {
        let o = points("origins", &origins)?;
        let i = points("insertions", &insertions)?;
        Ok(PyLayout {
            inner: Layout::new(radius, o, i).py()?,
        })
    }

    #[staticmethod]
    fn prototype() -> Self {
        PyLayout {
            inner: Layout::prototype(),
        }
    }

    #[staticmethod]
    #[pyo3(signature = (radius, n, origin_polar, insertion_polar, twist))]
    fn symmetric(
        radius: f64,
        n: usize,
        origin_polar: f64,
        insertion_polar: f64,
        twist: f64,
    ) -> PyResult<Self> {
        finite("origin_polar", origin_polar)?;
        finite("insertion_polar", insertion_polar)?;
        finite("twist", twist)?;
        if n > 1000 {
            return Err(bad(format!("n = {n}: at most 1000 tendons")));
        }
        Ok(PyLayout {
            inner: Layout::symmetric(radius, n, origin_polar, insertion_polar, twist).py()?,
        })
    }

    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Ok(PyLayout {
            inner: Layout::from_toml_str(text).py()?,
        })
    }

    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Ok(PyLayout {
            inner: Layout::from_json_str(text).py()?,
        })
    }

    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(PyLayout {
            inner: Layout::load(&path).py()?,
        })
    }

    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).py()
    }

    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    fn to_json(&self) -> String {
        self.inner.to_json_string()
    }

    #[getter]
    fn radius(&self) -> f64 {
        self.inner.radius()
    }

    #[getter]
    fn n_tendons(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn origins<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        flat(py, self.inner.origins())
    }

    #[getter]
    fn insertions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        flat(py, self.inner.insertions())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Layout(radius={}, n_tendons={})",
            self.inner.radius(),
            self.inner.len()
        )
    }

    /// Pickles through the JSON layout file (exact: serde_json writes every float round-trip).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let ctor = py.get_type::<PyLayout>().getattr("_from_raw_json")?;
        let args = PyTuple::new(py, [slf.get().inner_json()])?;
        Ok((ctor, args))
    }

    /// The layout of `to_json()` text, with the geometric checks of the constructor only (what a
    /// pickle needs: a layout that was valid stays valid).
    #[staticmethod]
    fn _from_raw_json(text: &str) -> PyResult<Self> {
        let inner: Layout = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        Ok(PyLayout { inner })
    }
}

impl PyLayout {
    fn inner_json(&self) -> String {
        serde_json::to_string(&self.inner).expect("a layout serialises")
    }
}

/// `(N, 3)` array of points.
pub fn flat<'py>(py: Python<'py>, p: &[Vec3]) -> Bound<'py, PyArrayDyn<f64>> {
    out(
        py,
        vec![p.len(), 3],
        p.iter().flat_map(|v| [v.x, v.y, v.z]).collect(),
    )
}
