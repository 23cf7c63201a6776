//! `tendon_joint._native`: the Python bindings of the `tendon_joint` library (PyO3, numpy). A thin
//! layer: every computation is the library's; this crate converts arrays, names bad input, turns
//! the library's errors into Python exceptions, releases the GIL for long calls and stops them on
//! Ctrl-C. The package `tendon_joint` (python/tendon_joint/) re-exports it; its stubs are
//! `_native.pyi` there.

mod analysis;
mod arrays;
mod control;
mod errors;
mod kinematics;
mod layout;
mod model;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<layout::PyLayout>()?;
    m.add_class::<model::PyParams>()?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<model::PySimulator>()?;
    m.add_class::<model::PySmoothCommand>()?;
    m.add_function(wrap_pyfunction!(model::simulate, m)?)?;
    for f in [
        wrap_pyfunction!(kinematics::arc_lengths, m)?,
        wrap_pyfunction!(kinematics::actuator_positions, m)?,
        wrap_pyfunction!(kinematics::moment_arms, m)?,
        wrap_pyfunction!(kinematics::tendon_jacobian, m)?,
        wrap_pyfunction!(kinematics::singularity_margin, m)?,
        wrap_pyfunction!(kinematics::inverse_kinematics, m)?,
        wrap_pyfunction!(kinematics::force_closure, m)?,
        wrap_pyfunction!(kinematics::closure_margin, m)?,
        wrap_pyfunction!(kinematics::min_pretension, m)?,
        wrap_pyfunction!(kinematics::quaternion_from_angles, m)?,
        wrap_pyfunction!(kinematics::rotation_matrix, m)?,
        wrap_pyfunction!(kinematics::angles_from_quaternion, m)?,
    ] {
        m.add_function(f)?;
    }
    analysis::register(m)?;
    control::register(m)?;
    Ok(())
}
