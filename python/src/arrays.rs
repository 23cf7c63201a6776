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
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;
use tj::geometry::rotation::{angles_from_quaternion, angles_from_rotation, rotation_from_angles};
use tj::statics::LANES;
use tj::{Mat3, Vec3};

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

/// The values of `a` (any shape) with its shape, unchecked; a contiguous array (the usual case)
/// is read in place.
fn raw_in<'a>(a: &'a Floats<'_>) -> (Cow<'a, [f64]>, Vec<usize>) {
    let shape = a.as_array().shape().to_vec();
    let data = match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    };
    (data, shape)
}

/// The first value of `data` that is not finite, as an error naming `name[index]` within `shape`
/// (`data` starts at flat index `offset` of the array).
fn check_finite(name: &str, shape: &[usize], offset: usize, data: &[f64]) -> Result<(), String> {
    // blocks without a branch a value (vectorised), then the position of the first bad value
    let all_finite = data
        .chunks(64)
        .all(|c| c.iter().fold(true, |ok, v| ok & v.is_finite()));
    if all_finite {
        return Ok(());
    }
    let Some(i) = data.iter().position(|v| !v.is_finite()) else {
        return Ok(());
    };
    let mut idx = Vec::with_capacity(shape.len());
    let mut rest = offset + i;
    for d in shape.iter().rev() {
        idx.push(rest % d);
        rest /= d;
    }
    idx.reverse();
    let idx: Vec<String> = idx.iter().map(|k| k.to_string()).collect();
    Err(format!(
        "{name}[{}] = {} is not finite",
        idx.join(", "),
        data[i]
    ))
}

/// The values of `a` (any shape), each finite, with its shape; a value that is not finite is named
/// with its index, `theta[3, 1] = nan`. A contiguous array (the usual case) is read in place.
pub fn values_in<'a>(name: &str, a: &'a Floats<'_>) -> PyResult<(Cow<'a, [f64]>, Vec<usize>)> {
    let (data, shape) = raw_in(a);
    check_finite(name, &shape, 0, &data).map_err(bad)?;
    Ok((data, shape))
}

/// [`values_in`], copied out.
pub fn values(name: &str, a: &Floats<'_>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    values_in(name, a).map(|(v, shape)| (v.into_owned(), shape))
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

/// Poses, given as angles `theta` (rad, `(3,)` or `(M, 3)`), as unit quaternions `q`
/// (`[w, x, y, z]`, `(4,)` or `(M, 4)`, normalised here) or as rotation matrices `rotation`
/// (`(3, 3)` or `(M, 3, 3)`, M to F, orthonormal with det +1 to [`ROTATION_TOLERANCE`]); exactly
/// one of the three. A contiguous float64 array is read in place, and [`map_poses`] checks and
/// converts the poses chunk by chunk as it uses them (one pass over memory, no copy): the
/// accessors are for its closures, after the check.
pub struct Poses<'a> {
    data: Cow<'a, [f64]>,
    shape: Vec<usize>,
    given: Given,
    len: usize,
    /// A single pose (outputs lose their first axis).
    pub one: bool,
}

#[derive(Clone, Copy, PartialEq)]
enum Given {
    Angles,
    Quaternions,
    Rotations,
}

impl Given {
    fn name(self) -> &'static str {
        match self {
            Given::Angles => "theta",
            Given::Quaternions => "q",
            Given::Rotations => "rotation",
        }
    }
    /// Values a pose.
    fn width(self) -> usize {
        match self {
            Given::Angles => 3,
            Given::Quaternions => 4,
            Given::Rotations => 9,
        }
    }
}

/// How far from orthonormal a given rotation matrix may be: max |R R^T - I|.
pub const ROTATION_TOLERANCE: f64 = 1e-9;

impl<'a> Poses<'a> {
    /// Reads `theta`, `q` or `rotation` (their shapes; the values are checked by [`map_poses`]).
    pub fn read(
        theta: Option<&'a Floats<'_>>,
        q: Option<&'a Floats<'_>>,
        rotation: Option<&'a Floats<'_>>,
    ) -> PyResult<Poses<'a>> {
        let (a, given) = match (theta, q, rotation) {
            (Some(t), None, None) => (t, Given::Angles),
            (None, Some(q), None) => (q, Given::Quaternions),
            (None, None, Some(r)) => (r, Given::Rotations),
            _ => {
                return Err(bad(
                    "give the poses as theta (rad), as q ([w, x, y, z]) or as rotation (3 x 3, M to F), one of the three",
                ))
            }
        };
        let (data, shape) = raw_in(a);
        let name = given.name();
        let (len, one) = match (given, shape.as_slice()) {
            (Given::Rotations, [3, 3]) => (1, true),
            (Given::Rotations, [m, 3, 3]) => (*m, false),
            (Given::Rotations, _) => {
                return Err(bad(format!(
                    "rotation must have shape (3, 3) or (M, 3, 3); got {shape:?}"
                )))
            }
            (_, [c]) if *c == given.width() => (1, true),
            (_, [m, c]) if *c == given.width() => (*m, false),
            (_, _) => {
                let c = given.width();
                return Err(bad(format!(
                    "{name} must have shape ({c},) or (M, {c}); got {shape:?}"
                )));
            }
        };
        Ok(Poses {
            data,
            shape,
            given,
            len,
            one,
        })
    }

    /// Checks poses `range`: finite values, quaternions of non-zero norm, rotation matrices
    /// orthonormal with det +1. The error names the first bad one. Quaternions and matrices are
    /// checked in one pass: a value that is not finite fails their own test too, and is then named
    /// as such.
    fn check(&self, range: std::ops::Range<usize>) -> Result<(), String> {
        let w = self.given.width();
        let name = self.given.name();
        let data = &self.data[w * range.start..w * range.end];
        let pose_values = |k: usize| (w * (range.start + k), &data[w * k..w * k + w]);
        match self.given {
            Given::Angles => check_finite(name, &self.shape, w * range.start, data),
            Given::Quaternions => {
                let n2 = |c: &[f64]| raw_quaternion(c).norm_squared();
                match data
                    .chunks_exact(4)
                    .position(|c| !(n2(c) > 0.0 && n2(c).is_finite()))
                {
                    None => Ok(()),
                    Some(k) => {
                        let (offset, c) = pose_values(k);
                        check_finite(name, &self.shape, offset, c)?;
                        let i = range.start + k;
                        Err(if n2(c) == 0.0 {
                            format!("q[{i}] has zero norm: not an orientation")
                        } else {
                            format!("q[{i}] is too large to normalise: |q|^2 overflows")
                        })
                    }
                }
            }
            // all of them without a branch first (the usual case), then the first bad one
            Given::Rotations if data.chunks_exact(9).fold(true, |ok, c| ok & is_rotation(c)) => {
                Ok(())
            }
            Given::Rotations => match data.chunks_exact(9).position(|c| !is_rotation(c)) {
                None => Ok(()),
                Some(k) => {
                    let (offset, c) = pose_values(k);
                    check_finite(name, &self.shape, offset, c)?;
                    let m = Mat3::from_row_slice(c);
                    let off = (m * m.transpose() - Mat3::identity()).abs().max();
                    Err(format!(
                        "rotation[{}] is not a rotation matrix: max |R R^T - I| = {off:.3e} \
                         (at most {ROTATION_TOLERANCE:e}), det R = {:.6}",
                        range.start + k,
                        m.determinant()
                    ))
                }
            },
        }
    }

    /// The unit quaternion of pose `i` of `q`.
    #[inline(always)]
    fn quaternion(&self, i: usize) -> UnitQuaternion<f64> {
        let raw = raw_quaternion(&self.data[4 * i..4 * i + 4]);
        UnitQuaternion::new_unchecked(raw / raw.norm())
    }

    /// The angles of pose `i` of `theta`.
    #[inline(always)]
    fn theta(&self, i: usize) -> [f64; 3] {
        let c = &self.data[3 * i..3 * i + 3];
        [c[0], c[1], c[2]]
    }

    /// The rotation matrix of pose `i` of `rotation` (M to F).
    #[inline(always)]
    fn matrix(&self, i: usize) -> Rotation3<f64> {
        Rotation3::from_matrix_unchecked(Mat3::from_row_slice(&self.data[9 * i..9 * i + 9]))
    }

    /// The angles `[theta1, theta2, theta3]` (rad) of pose `i`.
    pub fn angles(&self, i: usize) -> [f64; 3] {
        match self.given {
            Given::Angles => self.theta(i),
            Given::Quaternions => angles_from_quaternion(&self.quaternion(i)),
            Given::Rotations => angles_from_rotation(&self.matrix(i)),
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.len
    }

    /// The output shape for per-pose values of shape `inner`.
    pub fn shape(&self, inner: &[usize]) -> Vec<usize> {
        let mut s = if self.one { vec![] } else { vec![self.len()] };
        s.extend_from_slice(inner);
        s
    }
}

/// Whether the row-major 3 x 3 `c` is orthonormal to [`ROTATION_TOLERANCE`] with det +1: its rows
/// unit and orthogonal (R R^T = I), and r0 . (r1 x r2) > 0. Written out as comparisons joined by
/// `&`, without a branch or a NaN-aware `max`, because a vectorised call checks every pose. False
/// for any value that is not finite (NaN fails every comparison, an infinity the bound).
#[inline]
fn is_rotation(c: &[f64]) -> bool {
    is_rotation_of(c.try_into().expect("9 values a pose"))
}

/// Every pose of `r` (entry k of pose l at `r[k][l]`) passes [`is_rotation`]; computed for all
/// of them, without a branch, so that it runs in vector registers.
#[inline]
fn rotations_in_lanes(r: &[[f64; LANES]; 9]) -> bool {
    (0..LANES).fold(true, |ok, l| {
        ok & is_rotation_of(&std::array::from_fn(|k| r[k][l]))
    })
}

/// [`is_rotation`] of the nine entries, row-major.
#[inline(always)]
fn is_rotation_of(c: &[f64; 9]) -> bool {
    let dot = |i: usize, j: usize| c[i] * c[j] + c[i + 1] * c[j + 1] + c[i + 2] * c[j + 2];
    let near = |x: f64, to: f64| (x - to).abs() <= ROTATION_TOLERANCE;
    // r0 . (r1 x r2)
    let det = c[0] * (c[4] * c[8] - c[5] * c[7]) - c[1] * (c[3] * c[8] - c[5] * c[6])
        + c[2] * (c[3] * c[7] - c[4] * c[6]);
    near(dot(0, 0), 1.0)
        & near(dot(3, 3), 1.0)
        & near(dot(6, 6), 1.0)
        & near(dot(0, 3), 0.0)
        & near(dot(0, 6), 0.0)
        & near(dot(3, 6), 0.0)
        & (det > 0.0)
}

/// `[w, x, y, z]` as a quaternion.
#[inline]
fn raw_quaternion(c: &[f64]) -> Quaternion<f64> {
    Quaternion::new(c[0], c[1], c[2], c[3])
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
pub const CHUNK: usize = 1 << 14;

/// `f(i, R_i)` of every pose, in order, on all cores, in chunks, each chunk checked first
/// ([`Poses::check`]: the first bad pose is refused by name, and the chunk is in cache when it is
/// used); small calls run on the calling thread, larger ones through [`interruptible`]. The loop
/// is made once per pose form, so that `R_i` is computed where `f` uses it (in registers, not
/// stored and loaded back).
pub fn map_poses<T: Send>(
    py: Python<'_>,
    poses: &Poses<'_>,
    f: impl Fn(usize, &Rotation3<f64>) -> T + Sync + Send,
) -> PyResult<Vec<T>> {
    match poses.given {
        Given::Angles => map_with(py, poses, |i| rotation_from_angles(poses.theta(i)), f),
        Given::Quaternions => map_with(py, poses, |i| poses.quaternion(i).to_rotation_matrix(), f),
        Given::Rotations => map_with(py, poses, |i| poses.matrix(i), f),
    }
}

/// [`map_poses`] with `rot(i)` the rotation of pose `i`.
#[inline(always)]
fn map_with<T: Send>(
    py: Python<'_>,
    poses: &Poses<'_>,
    rot: impl Fn(usize) -> Rotation3<f64> + Sync + Send,
    f: impl Fn(usize, &Rotation3<f64>) -> T + Sync + Send,
) -> PyResult<Vec<T>> {
    let pose = |i| f(i, &rot(i));
    chunked(py, poses, true, |range, serial, out| {
        if serial {
            out.extend(range.map(pose));
        } else {
            out.par_extend(range.into_par_iter().map(pose));
        }
        true
    })
}

/// Runs `run(range, serial, out)` over the poses' chunks, in order, each checked first
/// ([`Poses::check`]) or, with `precheck` false, by `run` as it goes: `run` returns false when a
/// pose of its range is bad, and the check then names it. Small calls run on the calling thread,
/// larger ones through [`interruptible`]. `serial`: one core (RAYON_NUM_THREADS=1), where the
/// chunk runs on the worker thread without handing it to the pool and waking a thread for it.
#[inline(always)]
fn chunked<T: Send>(
    py: Python<'_>,
    poses: &Poses<'_>,
    precheck: bool,
    run: impl Fn(std::ops::Range<usize>, bool, &mut Vec<T>) -> bool + Sync + Send,
) -> PyResult<Vec<T>> {
    let checked = |range: std::ops::Range<usize>, serial: bool, out: &mut Vec<T>| {
        if precheck {
            poses.check(range.clone())?;
        }
        if run(range.clone(), serial, out) {
            Ok(())
        } else {
            poses.check(range)
        }
    };
    let m = poses.len();
    if m <= 1024 {
        let mut out = Vec::with_capacity(m);
        checked(0..m, true, &mut out).map_err(bad)?;
        return Ok(out);
    }
    let serial = rayon::current_num_threads() == 1;
    let all = interruptible(py, |stop| {
        let mut out = Vec::with_capacity(m);
        for start in (0..m).step_by(CHUNK) {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let end = (start + CHUNK).min(m);
            if let Err(e) = checked(start..end, serial, &mut out) {
                return Some(Err(e));
            }
        }
        Some(Ok(out))
    })?;
    match all {
        None => Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("stopped")),
        Some(r) => r.map_err(bad),
    }
}

/// Like [`map_poses`], for a function of the pose alone that the library also evaluates
/// [`LANES`] poses at a time (`lanes`, on the rotations' entries across the poses, as
/// [`statics::force_closure_lanes`](tj::statics::force_closure_lanes) takes them); `one` serves
/// the last poses of a chunk. Each pose's result is `one`'s.
pub fn map_pose_lanes<T: Send + Copy + Default>(
    py: Python<'_>,
    poses: &Poses<'_>,
    one: impl Fn(&Rotation3<f64>) -> T + Sync + Send,
    lanes: impl Fn(&[[f64; LANES]; 9]) -> [T; LANES] + Sync + Send,
) -> PyResult<Vec<T>> {
    match poses.given {
        Given::Angles => lanes_with(
            py,
            poses,
            |i| rotation_from_angles(poses.theta(i)),
            one,
            lanes,
        ),
        Given::Quaternions => lanes_with(
            py,
            poses,
            |i| poses.quaternion(i).to_rotation_matrix(),
            one,
            lanes,
        ),
        Given::Rotations => lanes_with(py, poses, |i| poses.matrix(i), one, lanes),
    }
}

#[inline(always)]
fn lanes_with<T: Send + Copy + Default>(
    py: Python<'_>,
    poses: &Poses<'_>,
    rot: impl Fn(usize) -> Rotation3<f64> + Sync + Send,
    one: impl Fn(&Rotation3<f64>) -> T + Sync + Send,
    lanes: impl Fn(&[[f64; LANES]; 9]) -> [T; LANES] + Sync + Send,
) -> PyResult<Vec<T>> {
    // matrices given are checked here, LANES at a time, rather than in a pass of their own
    let in_lanes = poses.given == Given::Rotations;
    let bad_pose = AtomicBool::new(false);
    // the results of the poses from `b` (at most LANES, up to `end`)
    let block = |b: usize, end: usize| {
        let n = LANES.min(end - b);
        if n < LANES {
            let mut v = [T::default(); LANES];
            for (l, slot) in v.iter_mut().take(n).enumerate() {
                *slot = one(&rot(b + l));
            }
            return v.into_iter().take(n);
        }
        let mut r = [[0.0; LANES]; 9];
        for l in 0..LANES {
            let m = rot(b + l);
            for (k, row) in r.iter_mut().enumerate() {
                row[l] = m[(k / 3, k % 3)];
            }
        }
        if in_lanes && !rotations_in_lanes(&r) {
            bad_pose.store(true, Ordering::Relaxed);
        }
        lanes(&r).into_iter().take(LANES)
    };
    chunked(py, poses, !in_lanes, |range, serial, out| {
        let (start, end) = (range.start, range.end);
        if serial {
            out.extend(range.step_by(LANES).flat_map(|b| block(b, end)));
        } else {
            out.par_extend(
                range
                    .into_par_iter()
                    .step_by(LANES)
                    .flat_map_iter(|b| block(b, end)),
            );
        }
        // the poses of the last block are checked whole (Poses::check) when it is short
        let tail = (end - start) % LANES;
        !bad_pose.load(Ordering::Relaxed) && (!in_lanes || poses.check(end - tail..end).is_ok())
    })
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
