"""tendon_joint: the tendon-driven 3-DOF spherical joint of "A tendon-driven spherical joint".

The library's physics with numpy arrays in and out, SI units everywhere (m, N, N.m, rad, s):

* geometry: :class:`Layout` (r, origins O_n in the fixed frame F, insertions I_n in the moving
  frame M); kinematics of one pose or of M poses (:func:`arc_lengths`, eq. 1;
  :func:`actuator_positions`, eq. 2; :func:`moment_arms`, eqs. 3, 6; :func:`tendon_jacobian`,
  eq. 4; :func:`singularity_margin`, section II.B);
* statics: :func:`force_closure` (eq. 8), :func:`closure_margin`, :func:`min_pretension`
  (eqs. 9-10), :meth:`Model.static_forward_kinematics`;
* dynamics: :class:`Params`, :class:`Model`, :class:`Simulator` (``step(dt, h, tau_ext)``) and
  :func:`simulate` (eq. 7, generalised), :class:`SmoothCommand` (a command computed once, run on
  many models);
* control: :class:`OpenLoop` (eqs. 1-2, 9-10), :class:`LoadCompensation` (eq. 11),
  :class:`VisualServo` (eq. 12), :class:`OpticalTracker`, :func:`run_visual_servo`;
* analysis: :func:`workspace_grid`, :func:`tilt_maps`, :func:`tilt_cone`,
  :func:`workspace_fraction_monte_carlo`, :func:`evaluate_layout`, :func:`optimize_layout`,
  :func:`sensitivity`, :class:`SensitivityMonteCarlo`; :mod:`tendon_joint.sweep` runs sweeps on
  Dask.

Angles are ``theta = [theta1, theta2, theta3]`` with ``R = Rz(theta2) Ry(theta1) Rx(theta3)`` (fixed
axes, x first); quaternions are ``[w, x, y, z]`` with ``w >= 0``; ``R`` maps M to F. Bad input
raises ``ValueError`` with the library's message, naming the argument, parameter or tendon. Long
calls release the GIL and stop on Ctrl-C (``KeyboardInterrupt``).
"""

from ._native import (
    Layout,
    LoadCompensation,
    Model,
    OpenLoop,
    OpticalTracker,
    Params,
    SensitivityMonteCarlo,
    Simulator,
    SmoothCommand,
    TensionBounds,
    VisualServo,
    actuator_positions,
    angles_from_quaternion,
    arc_lengths,
    closure_margin,
    evaluate_layout,
    force_closure,
    inverse_kinematics,
    min_pretension,
    moment_arms,
    optimize_layout,
    quaternion_from_angles,
    rotation_matrix,
    run_visual_servo,
    sensitivity,
    simulate,
    singularity_margin,
    tendon_jacobian,
    tilt_cone,
    tilt_maps,
    workspace_fraction_monte_carlo,
    workspace_grid,
)

__all__ = [
    "Layout",
    "LoadCompensation",
    "Model",
    "OpenLoop",
    "OpticalTracker",
    "Params",
    "SensitivityMonteCarlo",
    "Simulator",
    "SmoothCommand",
    "TensionBounds",
    "VisualServo",
    "actuator_positions",
    "angles_from_quaternion",
    "arc_lengths",
    "closure_margin",
    "evaluate_layout",
    "force_closure",
    "inverse_kinematics",
    "min_pretension",
    "moment_arms",
    "optimize_layout",
    "quaternion_from_angles",
    "rotation_matrix",
    "run_visual_servo",
    "sensitivity",
    "simulate",
    "singularity_margin",
    "tendon_jacobian",
    "tilt_cone",
    "tilt_maps",
    "workspace_fraction_monte_carlo",
    "workspace_grid",
]
