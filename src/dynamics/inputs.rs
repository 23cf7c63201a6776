//! The inputs of the joint: actuator positions `h_n` and the external torque, held over a step
//! ([`Inputs`]) or given as functions of time ([`InputSignal`], [`HermiteInput`]), checked once per
//! step and turned into the per-tendon quantities the right-hand side needs (`Drives`).

use crate::mechanics::{free_length, stiffness};
use crate::model::Model;
use crate::Vec3;
use smallvec::SmallVec;

use super::state::StepError;

/// Inputs, held constant over a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Actuator positions h_n (m), a pull positive. Length N.
    pub h: Vec<f64>,
    /// External torque on the ball, in F (N.m).
    pub tau_ext: Vec3,
}

impl Inputs {
    /// All actuators at 0 and no external torque.
    pub fn zeros(n: usize) -> Inputs {
        Inputs {
            h: vec![0.0; n],
            tau_ext: Vec3::zeros(),
        }
    }
}

/// Per-tendon quantities fixed while the inputs are held: h_n, k_n(h_n), L0_n.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Drive {
    /// h_n (m).
    pub(crate) h: f64,
    /// k_n(h_n) (N/m).
    pub(crate) k: f64,
    /// L0_n (m).
    pub(crate) l0: f64,
}

/// One [`Drive`] per tendon.
pub(crate) type Drives = SmallVec<[Drive; 8]>;

impl Model {
    /// Checks inputs: length N, finite, and a positive free length for every tendon.
    pub fn check_inputs(&self, inputs: &Inputs) -> Result<(), StepError> {
        self.drives(inputs).map(|_| ())
    }

    pub(crate) fn drives(&self, inputs: &Inputs) -> Result<Drives, StepError> {
        let n = self.n_tendons();
        if inputs.h.len() != n {
            return Err(StepError::WrongLength {
                expected: n,
                got: inputs.h.len(),
            });
        }
        for (name, v) in ["tau_ext_x", "tau_ext_y", "tau_ext_z"]
            .iter()
            .zip(inputs.tau_ext.iter())
        {
            if !v.is_finite() {
                return Err(StepError::NotFinite {
                    name: name.to_string(),
                    value: *v,
                });
            }
        }
        let p = &self.params;
        let mut d = Drives::new();
        for (i, (&h, &l0)) in inputs.h.iter().zip(&self.rest_lengths).enumerate() {
            if !h.is_finite() {
                return Err(StepError::NotFinite {
                    name: format!("h{}", i + 1),
                    value: h,
                });
            }
            let free = free_length(p.l_route, l0, h);
            if free <= 0.0 {
                return Err(StepError::NoFreeLength {
                    tendon: i + 1,
                    h,
                    free,
                });
            }
            d.push(Drive {
                h,
                k: stiffness(p.ea, p.l_route, l0, h),
                l0,
            });
        }
        Ok(d)
    }
}

/// Actuator positions and external torque as functions of absolute time (for `Model::advance`).
pub trait InputSignal {
    /// Writes `h_n(t)` (m) into `h` (length N).
    fn h(&self, t: f64, h: &mut [f64]);
    /// The external torque at t (N.m, F); zero unless overridden.
    fn tau_ext(&self, _t: f64) -> Vec3 {
        Vec3::zeros()
    }
}

/// A C1 command through samples `h(t0 + k dt)`: cubic Hermite pieces with central-difference slopes
/// (one-sided at the ends). Beyond the last sample it holds the last value.
#[derive(Debug, Clone, PartialEq)]
pub struct HermiteInput {
    t0: f64,
    dt: f64,
    values: Vec<Vec<f64>>,
    slopes: Vec<Vec<f64>>,
}

impl HermiteInput {
    /// Samples at `t0, t0 + dt, ...` (s); each sample has N actuator positions (m). Needs >= 2 samples.
    pub fn new(t0: f64, dt: f64, values: Vec<Vec<f64>>) -> HermiteInput {
        assert!(
            values.len() >= 2 && dt > 0.0,
            "HermiteInput needs >= 2 samples and dt > 0"
        );
        let m = values.len();
        let slopes = (0..m)
            .map(|k| {
                let (a, b, span) = if k == 0 {
                    (0, 1, dt)
                } else if k == m - 1 {
                    (m - 2, m - 1, dt)
                } else {
                    (k - 1, k + 1, 2.0 * dt)
                };
                values[a]
                    .iter()
                    .zip(&values[b])
                    .map(|(x, y)| (y - x) / span)
                    .collect()
            })
            .collect();
        HermiteInput {
            t0,
            dt,
            values,
            slopes,
        }
    }

    /// The number of signals (N, one per actuator).
    pub fn width(&self) -> usize {
        self.values[0].len()
    }
}

impl InputSignal for HermiteInput {
    #[inline]
    fn h(&self, t: f64, h: &mut [f64]) {
        let x = ((t - self.t0) / self.dt).max(0.0);
        let k = (x.floor() as usize).min(self.values.len() - 2);
        let s = (x - k as f64).min(1.0);
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        let (v0, v1, m0, m1) = (
            &self.values[k],
            &self.values[k + 1],
            &self.slopes[k],
            &self.slopes[k + 1],
        );
        for n in 0..h.len() {
            h[n] = h00 * v0[n] + h10 * self.dt * m0[n] + h01 * v1[n] + h11 * self.dt * m1[n];
        }
    }
}

/// How the integrator sees the inputs: held (`VARYING = false`) or re-evaluated at each stage.
pub(crate) trait Excite {
    const VARYING: bool;
    fn set(&self, model: &Model, t: f64, drives: &mut Drives, tau: &mut Vec3);
}

pub(crate) struct Held;

impl Excite for Held {
    const VARYING: bool = false;
    #[inline(always)]
    fn set(&self, _: &Model, _: f64, _: &mut Drives, _: &mut Vec3) {}
}

pub(crate) struct Signal<'a, S: InputSignal>(pub(crate) &'a S);

impl<S: InputSignal> Excite for Signal<'_, S> {
    const VARYING: bool = true;
    #[inline(always)]
    fn set(&self, model: &Model, t: f64, drives: &mut Drives, tau: &mut Vec3) {
        // on the stack for up to 8 tendons: this runs at every stage of every step
        let n = drives.len();
        let mut stack = [0.0; 8];
        let mut heap = Vec::new();
        let h: &mut [f64] = if n <= stack.len() {
            &mut stack[..n]
        } else {
            heap.resize(n, 0.0);
            &mut heap
        };
        self.0.h(t, h);
        let p = &model.params;
        for (d, hn) in drives.iter_mut().zip(h.iter()) {
            d.h = *hn;
            d.k = stiffness(p.ea, p.l_route, d.l0, *hn);
        }
        *tau = self.0.tau_ext(t);
    }
}
