//! numpy in, numpy out: the checks every input passes (shape, and finite values, named by the
//! argument and index), the outputs' shapes, and the runner of long calls, which releases the GIL
//! and stops on Ctrl-C.

use crate::errors::bad;
use nalgebra::{Quaternion, Rotation3, UnitQuaternion};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;
use tj::geometry::rotation::rotation_from_angles;
use tj::Vec3;

/// Any array-like of floats (a list, a tuple, a numpy array of any float or int type).
pub type Floats<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// Refuses a non-finite scalar, naming it.
pub fn finite(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(format!("{name} = {v} is not finite")))
    }
}

/// The values of `a` (any shape), each finite, with its shape; a value that is not finite is named
/// with its index, `theta[3, 1] = nan`.
pub fn values(name: &str, a: &Floats<'_>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let view = a.as_array();
    let shape = view.shape().to_vec();
    // contiguous (the usual case): one copy; otherwise element by element
    let data: Vec<f64> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        let mut idx = Vec::with_capacity(shape.len());
        let mut rest = i;
        for d in shape.iter().rev() {
            idx.push(rest % d);
            rest /= d;
        }
        idx.reverse();
        let idx: Vec<String> = idx.iter().map(|k| k.to_string()).collect();
        return Err(bad(format!(
            "{name}[{}] = {} is not finite",
            idx.join(", "),
            data[i]
        )));
    }
    Ok((data, shape))
}

/// A vector of `len` finite values (`len = None`: any length).
pub fn vector(name: &str, a: &Floats<'_>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let (v, shape) = values(name, a)?;
    if shape.len() != 1 || len.is_some_and(|n| n != v.len()) {
        let want = len.map_or("a vector".to_string(), |n| format!("shape ({n},)"));
        return Err(bad(format!("{name} must have {want}; got shape {shape:?}")));
    }
    Ok(v)
}

/// A 3-vector (N.m, m, ...), zero when absent.
pub fn vec3(name: &str, a: Option<&Floats<'_>>) -> PyResult<Vec3> {
    match a {
        None => Ok(Vec3::zeros()),
        Some(a) => Ok(Vec3::from_column_slice(&vector(name, a, Some(3))?)),
    }
}

/// `[f64; 3]` of a 3-vector.
pub fn array3(name: &str, a: &Floats<'_>) -> PyResult<[f64; 3]> {
    let v = vector(name, a, Some(3))?;
    Ok([v[0], v[1], v[2]])
}

/// Rows of `cols` finite values: a `(cols,)` array is one row (`one = true`), `(M, cols)` is M.
pub fn rows(name: &str, a: &Floats<'_>, cols: usize) -> PyResult<(Vec<f64>, usize, bool)> {
    let (v, shape) = values(name, a)?;
    match shape.as_slice() {
        [c] if *c == cols => Ok((v, 1, true)),
        [m, c] if *c == cols => Ok((v, *m, false)),
        _ => Err(bad(format!(
            "{name} must have shape ({cols},) or (M, {cols}); got {shape:?}"
        ))),
    }
}

/// Poses, given as angles `theta` (rad, `(3,)` or `(M, 3)`) or as unit quaternions `q`
/// (`[w, x, y, z]`, `(4,)` or `(M, 4)`, normalised here); exactly one of the two.
pub struct Poses {
    given: Given,
    /// A single pose (outputs lose their first axis).
    pub one: bool,
}

enum Given {
    Angles(Vec<[f64; 3]>),
    Quaternions(Vec<UnitQuaternion<f64>>),
}

impl Poses {
    /// Reads `theta` or `q`.
    pub fn read(theta: Option<&Floats<'_>>, q: Option<&Floats<'_>>) -> PyResult<Poses> {
        match (theta, q) {
            (Some(t), None) => {
                let (v, _, one) = rows("theta", t, 3)?;
                let theta = v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
                Ok(Poses {
                    given: Given::Angles(theta),
                    one,
                })
            }
            (None, Some(q)) => {
                let (v, _, one) = rows("q", q, 4)?;
                let mut qs = Vec::with_capacity(v.len() / 4);
                for (i, c) in v.chunks_exact(4).enumerate() {
                    let raw = Quaternion::new(c[0], c[1], c[2], c[3]);
                    let n = raw.norm();
                    if n == 0.0 {
                        return Err(bad(format!("q[{i}] has zero norm: not an orientation")));
                    }
                    qs.push(UnitQuaternion::new_unchecked(raw / n));
                }
                Ok(Poses {
                    given: Given::Quaternions(qs),
                    one,
                })
            }
            _ => Err(bad(
                "give the poses as theta (rad) or as q ([w, x, y, z]), one of the two",
            )),
        }
    }

    /// The rotation `R` (M to F) of pose `i`.
    #[inline]
    pub fn rotation(&self, i: usize) -> Rotation3<f64> {
        match &self.given {
            Given::Angles(t) => rotation_from_angles(t[i]),
            Given::Quaternions(q) => q[i].to_rotation_matrix(),
        }
    }

    /// The angles `[theta1, theta2, theta3]` (rad) of pose `i`.
    pub fn angles(&self, i: usize) -> [f64; 3] {
        match &self.given {
            Given::Angles(t) => t[i],
            Given::Quaternions(q) => tj::geometry::rotation::angles_from_quaternion(&q[i]),
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        match &self.given {
            Given::Angles(t) => t.len(),
            Given::Quaternions(q) => q.len(),
        }
    }

    /// The output shape for per-pose values of shape `inner`.
    pub fn shape(&self, inner: &[usize]) -> Vec<usize> {
        let mut s = if self.one { vec![] } else { vec![self.len()] };
        s.extend_from_slice(inner);
        s
    }
}

/// A float array of `shape` from row-major `data`.
pub fn out<'py>(py: Python<'py>, shape: Vec<usize>, data: Vec<f64>) -> Bound<'py, PyArrayDyn<f64>> {
    ArrayD::from_shape_vec(IxDyn(&shape), data)
        .expect("the data fills the shape")
        .into_pyarray(py)
}

/// A bool array of `shape` from row-major `data`.
pub fn out_bool<'py>(
    py: Python<'py>,
    shape: Vec<usize>,
    data: Vec<bool>,
) -> Bound<'py, PyArrayDyn<bool>> {
    ArrayD::from_shape_vec(IxDyn(&shape), data)
        .expect("the data fills the shape")
        .into_pyarray(py)
}

/// How often a long call looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a thread of its own with the GIL released, and looks for Ctrl-C every 20 ms
/// while it runs. On Ctrl-C (or any signal handler that raises) it sets the flag `work` is given,
/// waits for `work` to stop at its next check, and returns the signal's exception
/// (`KeyboardInterrupt`). Other Python threads run meanwhile.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<()>();
    std::thread::scope(|s| {
        let stop = &stop;
        let handle = s.spawn(move || {
            let r = work(stop);
            let _ = tx.send(());
            r
        });
        let mut rx = rx;
        loop {
            let (done, back) = py.detach(move || {
                let r = rx.recv_timeout(SIGNAL_POLL);
                (r, rx)
            });
            rx = back;
            // a result, or the worker ended without one (it panicked)
            if !matches!(done, Err(mpsc::RecvTimeoutError::Timeout)) {
                break;
            }
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                // the work stops at its next check; its result is dropped
                let _ = py.detach(|| handle.join());
                return Err(e);
            }
        }
        py.detach(|| handle.join()).map_err(|_| {
            PyRuntimeError::new_err(
                "internal error in tendon_joint (a Rust panic); please report it",
            )
        })
    })
}

/// Poses per chunk of a vectorised call: the GIL-free work between two looks at the stop flag.
pub const CHUNK: usize = 1 << 15;

/// `f(i, R_i)` of every pose, in order, on all cores, in chunks; small calls run on the calling
/// thread, larger ones through [`interruptible`].
pub fn map_poses<T: Send>(
    py: Python<'_>,
    poses: &Poses,
    f: impl Fn(usize, &Rotation3<f64>) -> T + Sync + Send,
) -> PyResult<Vec<T>> {
    let m = poses.len();
    if m <= 1024 {
        return Ok((0..m).map(|i| f(i, &poses.rotation(i))).collect());
    }
    let all = interruptible(py, |stop| {
        let mut out = Vec::with_capacity(m);
        for start in (0..m).step_by(CHUNK) {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let end = (start + CHUNK).min(m);
            out.par_extend(
                (start..end)
                    .into_par_iter()
                    .map(|i| f(i, &poses.rotation(i))),
            );
        }
        Some(out)
    })?;
    all.ok_or_else(|| pyo3::exceptions::PyKeyboardInterrupt::new_err("stopped"))
}

/// The first error of per-pose results, as `pose i: message`.
pub fn first_error<T, E: crate::errors::Classify>(
    results: Vec<Result<T, E>>,
    one: bool,
) -> PyResult<Vec<T>> {
    let mut out = Vec::with_capacity(results.len());
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(v) => out.push(v),
            Err(e) => {
                let kind = e.kind();
                let msg = if one {
                    e.to_string()
                } else {
                    format!("pose {i}: {e}")
                };
                return Err(crate::errors::to_py(Message(msg, kind)));
            }
        }
    }
    Ok(out)
}

/// A message with the exception kind of the error it came from.
struct Message(String, crate::errors::Kind);

impl std::fmt::Display for Message {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl crate::errors::Classify for Message {
    fn kind(&self) -> crate::errors::Kind {
        self.1
    }
}
