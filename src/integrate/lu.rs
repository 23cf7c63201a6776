//! A 7x7 LU factorisation with partial pivoting for the Rosenbrock stages: fixed size, no
//! allocation, deterministic (the same pivots and operations every time).

use crate::dynamics::state::StateVector;

/// LU factors of a 7x7 matrix with partial pivoting (deterministic; no allocation).
pub(crate) struct Lu7 {
    lu: [[f64; 7]; 7],
    perm: [usize; 7],
}

#[allow(clippy::needless_range_loop)] // index loops read best for the elimination
impl Lu7 {
    /// Factors `m`; `None` if a pivot is zero or not finite (the caller shortens the step).
    pub(crate) fn new(mut m: [[f64; 7]; 7]) -> Option<Lu7> {
        let mut perm = [0, 1, 2, 3, 4, 5, 6];
        for k in 0..7 {
            let mut p = k;
            for i in k + 1..7 {
                if m[i][k].abs() > m[p][k].abs() {
                    p = i;
                }
            }
            let piv = m[p][k];
            if !(piv.is_finite() && piv != 0.0) {
                return None;
            }
            m.swap(k, p);
            perm.swap(k, p);
            let inv = 1.0 / piv;
            for i in k + 1..7 {
                let l = m[i][k] * inv;
                m[i][k] = l;
                if l != 0.0 {
                    for j in k + 1..7 {
                        m[i][j] -= l * m[k][j];
                    }
                }
            }
        }
        Some(Lu7 { lu: m, perm })
    }

    /// Solves `M x = b`.
    #[inline]
    pub(crate) fn solve(&self, b: StateVector) -> StateVector {
        let mut x: StateVector = std::array::from_fn(|i| b[self.perm[i]]);
        for i in 1..7 {
            let mut s = x[i];
            for j in 0..i {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..7).rev() {
            let mut s = x[i];
            for j in i + 1..7 {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s / self.lu[i][i];
        }
        x
    }
}
