//! Kinematics and statics of one pose or of M poses (`theta` of shape `(3,)` or `(M, 3)`, rad; or
//! quaternions `q`, `(4,)` or `(M, 4)`): the library's functions applied pose by pose on all cores,
//! with the GIL released and Ctrl-C checked between chunks.

use crate::arrays::{
    finite, first_error, map_pose_lanes, map_poses, out, out_bool, vec3, Floats, Poses,
};
use crate::layout::PyLayout;
use nalgebra::Matrix3xX;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tj::geometry::kinematics::{
    actuator_positions as ik_h, arc_lengths as ik_l, moment_arms as ik_a,
    singularity_margin as ik_sing, tendon_jacobian as ik_p,
};
use tj::geometry::rotation::{quaternion_from_angles as q_of, quaternion_wxyz};
use tj::statics;

type Array<'py> = Bound<'py, PyArrayDyn<f64>>;

/// Per-pose values of shape `inner` (row-major, `f` gives each pose's), as one array with the
/// poses' axis in front.
fn per_pose<'py, V: AsRef<[f64]> + Send>(
    py: Python<'py>,
    poses: &Poses<'_>,
    inner: &[usize],
    f: impl Fn(usize, &nalgebra::Rotation3<f64>) -> V + Sync + Send,
) -> PyResult<Array<'py>> {
    let v = map_poses(py, poses, f)?;
    let flat = v.iter().flat_map(|x| x.as_ref().iter().copied()).collect();
    Ok(out(py, poses.shape(inner), flat))
}

/// A 3 x N matrix, row-major.
fn rows3(m: &Matrix3xX<f64>) -> Vec<f64> {
    (0..3)
        .flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)]))
        .collect()
}

/// Arc lengths `L_n = r phi_n` (m), eq. 1: `(N,)` or `(M, N)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn arc_lengths<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[l.len()], |_, r| ik_l(l, r))
}

/// Actuator positions `h_n = L0_n - L_n(R)` (m), eq. 2 (inverse kinematics of inextensible
/// tendons): `(N,)` or `(M, N)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn actuator_positions<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[l.len()], |_, r| ik_h(l, r))
}

/// Moment arms `A(R) = [r u_1 ... r u_N]` (m, in F), eqs. 3, 6: `(3, N)` or `(M, 3, N)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn moment_arms<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[3, l.len()], |_, r| rows3(&ik_a(l, r)))
}

/// The tendon Jacobian `P(theta) = dh/dtheta = E(theta)^T A` (m/rad), eq. 4: `(3, N)` or
/// `(M, 3, N)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn tendon_jacobian<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[3, l.len()], |i, _| {
        rows3(&ik_p(l, poses.angles(i)))
    })
}

/// The singularity margin `min_n sin(phi_n)` (section II.B): `()` or `(M,)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn singularity_margin<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[], |_, r| [ik_sing(l, r)])
}

/// Everything `tendon-joint ik` prints, for one pose or M: theta, q, L, h, moment_arms, P,
/// singularity_margin.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn inverse_kinematics<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    let n = l.len();
    let rows = map_poses(py, &poses, |i, r| {
        let th = poses.angles(i);
        (
            th,
            quaternion_wxyz(&q_of(th)),
            ik_l(l, r),
            ik_h(l, r),
            rows3(&ik_a(l, r)),
            rows3(&ik_p(l, th)),
            ik_sing(l, r),
        )
    })?;
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&_) -> Vec<f64>| rows.iter().flat_map(f).collect::<Vec<f64>>();
    d.set_item("theta", out(py, poses.shape(&[3]), col(&|r| r.0.to_vec())))?;
    d.set_item("q", out(py, poses.shape(&[4]), col(&|r| r.1.to_vec())))?;
    d.set_item("L", out(py, poses.shape(&[n]), col(&|r| r.2.clone())))?;
    d.set_item("h", out(py, poses.shape(&[n]), col(&|r| r.3.clone())))?;
    d.set_item(
        "moment_arms",
        out(py, poses.shape(&[3, n]), col(&|r| r.4.clone())),
    )?;
    d.set_item("P", out(py, poses.shape(&[3, n]), col(&|r| r.5.clone())))?;
    d.set_item(
        "singularity_margin",
        out(py, poses.shape(&[]), col(&|r| vec![r.6])),
    )?;
    Ok(d)
}

/// Force closure (eq. 8): tensions `t > 0` with `A t = 0` exist, A of rank 3: `bool` or `(M,)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn force_closure<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Bound<'py, PyArrayDyn<bool>>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    let v = map_pose_lanes(
        py,
        &poses,
        |r| statics::force_closure(l, r),
        |r| statics::force_closure_lanes(l, r),
    )?;
    Ok(out_bool(py, poses.shape(&[]), v))
}

/// The force-closure margin (dimensionless, positive exactly with force closure): `()` or `(M,)`.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, *, q=None, rotation=None))]
pub fn closure_margin<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let l = &layout.inner;
    per_pose(py, &poses, &[], |_, r| [statics::closure_margin(l, r)])
}

/// Minimum-pretension tensions (N), eqs. 9-10: `A t + load = 0`, `min t = t_min`: `(N,)` or
/// `(M, N)`. A pose without force closure raises ValueError naming the pose.
#[pyfunction]
#[pyo3(signature = (layout, theta=None, t_min=0.0, load=None, *, q=None, rotation=None))]
pub fn min_pretension<'py>(
    py: Python<'py>,
    layout: &PyLayout,
    theta: Option<Floats<'py>>,
    t_min: f64,
    load: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
    rotation: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), rotation.as_ref())?;
    let load = vec3("load", load.as_ref())?;
    finite("t_min", t_min)?;
    let l = &layout.inner;
    let v = map_poses(py, &poses, |_, r| {
        statics::min_pretension(l, r, t_min, &load)
    })?;
    let v = first_error(v, poses.one)?;
    Ok(out(py, poses.shape(&[l.len()]), v.concat()))
}

/// Unit quaternions `[w, x, y, z]` (`w >= 0`) of angles `theta` (rad): `(4,)` or `(M, 4)`.
#[pyfunction]
pub fn quaternion_from_angles<'py>(py: Python<'py>, theta: Floats<'py>) -> PyResult<Array<'py>> {
    let poses = Poses::read(Some(&theta), None, None)?;
    per_pose(py, &poses, &[4], |i, _| {
        quaternion_wxyz(&q_of(poses.angles(i)))
    })
}

/// Rotation matrices `R` (M to F, row-major) of angles `theta` (rad) or quaternions `q`: `(3, 3)` or
/// `(M, 3, 3)`; what the `rotation=` argument of the pose functions takes.
#[pyfunction]
#[pyo3(signature = (theta=None, *, q=None))]
pub fn rotation_matrix<'py>(
    py: Python<'py>,
    theta: Option<Floats<'py>>,
    q: Option<Floats<'py>>,
) -> PyResult<Array<'py>> {
    let poses = Poses::read(theta.as_ref(), q.as_ref(), None)?;
    per_pose(py, &poses, &[3, 3], |_, r| {
        let m = r.matrix();
        std::array::from_fn::<f64, 9, _>(|k| m[(k / 3, k % 3)])
    })
}

/// Angles `[theta1, theta2, theta3]` (rad) of quaternions `q` (`[w, x, y, z]`, normalised here).
#[pyfunction]
pub fn angles_from_quaternion<'py>(py: Python<'py>, q: Floats<'py>) -> PyResult<Array<'py>> {
    let poses = Poses::read(None, Some(&q), None)?;
    per_pose(py, &poses, &[3], |i, _| poses.angles(i))
}
