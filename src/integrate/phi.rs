//! The matrix functions of the exponential integrator: `phi_0(A) = e^A`, `phi_1(A) = (e^A - I)/A`,
//! `phi_2`, `phi_3`, `phi_4` (`phi_k(z) = sum_j z^j/(j+k)!`) of a 7x7 matrix, by scaling, a Taylor
//! polynomial and the modified squaring of Skaflestad & Wright (2009, "The scaling and modified
//! squaring method for matrix functions related to the exponential", Appl. Numer. Math. 59,
//! eq. 2.4): `phi_k(2X) = 2^-k [phi_0(X) phi_k(X) + sum_{j=1..k} phi_j(X)/(k-j)!]`.
//!
//! The matrices of eq. 7 are badly scaled (q rows ~ h/2, omega rows ~ h k/J), so the matrix is
//! first balanced by a diagonal similarity that scales omega, which leaves the functions' values
//! unchanged (`phi(D A D^-1) = D phi(A) D^-1`) and keeps the squarings few.

// index loops read best for the matrix algebra (as in `lu`)
#![allow(clippy::needless_range_loop)]

/// A 7x7 matrix, row-major (the layout of the state Jacobian).
pub(crate) type Mat7 = [[f64; 7]; 7];

/// How many of the functions: `phi_0..phi_4`.
const N_PHI: usize = 5;

/// `phi_0..phi_4` of a matrix, and of half of it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Phi {
    /// `phi_k(A)`, k = 0..4.
    pub k: [Mat7; N_PHI],
    /// `phi_k(A/2)`, k = 0..4.
    pub half: [Mat7; N_PHI],
}

/// The Taylor degree, for a scaled matrix of infinity norm at most [`THETA`]: the first omitted
/// term of `phi_0` is below `THETA^15 / 15! = 7.6e-13`, and those of `phi_1..4` smaller still.
const DEGREE: usize = 14;
/// The norm bound of the scaled matrix.
const THETA: f64 = 1.0;

#[inline(always)]
fn mul(a: &Mat7, b: &Mat7) -> Mat7 {
    let mut c = [[0.0; 7]; 7];
    for i in 0..7 {
        for k in 0..7 {
            let aik = a[i][k];
            for j in 0..7 {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// `m v` for `m` stored by columns (`mt[j]` = column j): the sum of the columns times the
/// entries of `v`, which the compiler vectorises (a row-major product needs a horizontal sum per
/// row).
#[inline(always)]
pub(crate) fn apply_columns(mt: &Mat7, v: &[f64; 7]) -> [f64; 7] {
    let mut out = [0.0; 7];
    for (col, vj) in mt.iter().zip(v) {
        for (o, c) in out.iter_mut().zip(col) {
            *o += c * vj;
        }
    }
    out
}

fn identity() -> Mat7 {
    let mut m = [[0.0; 7]; 7];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn norm_inf(a: &Mat7) -> f64 {
    a.iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `phi_0..phi_4` of `a` and of `a/2`; `None` when `a` is not finite.
pub(crate) fn phi(a: &Mat7) -> Option<Phi> {
    if !a.iter().flatten().all(|x| x.is_finite()) {
        return None;
    }
    // balance: omega scaled by c so that the q-omega and omega-q blocks have equal norms
    let block = |rows: std::ops::Range<usize>, cols: std::ops::Range<usize>| {
        rows.map(|i| cols.clone().map(|j| a[i][j].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let (qw, wq) = (block(0..4, 4..7), block(4..7, 0..4));
    let c = if qw > 0.0 && wq > 0.0 {
        (qw / wq).sqrt()
    } else {
        1.0
    };
    let d = |i: usize| if i < 4 { 1.0 } else { c };
    let mut b = [[0.0; 7]; 7];
    for i in 0..7 {
        for j in 0..7 {
            b[i][j] = a[i][j] * d(i) / d(j);
        }
    }
    // scale by 2^-s, s >= 1 so that phi_1 of half the matrix comes out of the last squaring
    let nb = norm_inf(&b);
    let mut s = 1u32;
    while nb / f64::from(1u32 << s.min(30)) > THETA && s < 60 {
        s += 1;
    }
    let x_scale = 0.5f64.powi(s as i32);
    for v in b.iter_mut().flatten() {
        *v *= x_scale;
    }
    // Taylor: powers X^0..X^DEGREE, phi_k = sum_j X^j / (j + k)!
    let mut fact = [1.0f64; DEGREE + N_PHI];
    for i in 1..fact.len() {
        fact[i] = fact[i - 1] * i as f64;
    }
    let mut k = [[[0.0; 7]; 7]; N_PHI];
    let mut power = identity();
    for j in 0..=DEGREE {
        for (kk, m) in k.iter_mut().enumerate() {
            let w = 1.0 / fact[j + kk];
            for (mr, pr) in m.iter_mut().zip(&power) {
                for (mv, pv) in mr.iter_mut().zip(pr) {
                    *mv += w * pv;
                }
            }
        }
        if j < DEGREE {
            power = mul(&power, &b);
        }
    }
    // modified squaring, s times; phi_1 of the half is the value before the last one
    let mut half = k;
    for step in 0..s {
        if step + 1 == s {
            half = k;
        }
        let e = k[0];
        let mut next = [[[0.0; 7]; 7]; N_PHI];
        next[0] = mul(&e, &e);
        for kk in 1..N_PHI {
            let prod = mul(&e, &k[kk]);
            let scale = 0.5f64.powi(kk as i32);
            for i in 0..7 {
                for j in 0..7 {
                    let mut v = prod[i][j];
                    for jj in 1..=kk {
                        v += k[jj][i][j] / fact[kk - jj];
                    }
                    next[kk][i][j] = scale * v;
                }
            }
        }
        k = next;
    }
    // undo the balance
    let unbalance = |m: &mut Mat7| {
        for i in 0..7 {
            for j in 0..7 {
                m[i][j] *= d(j) / d(i);
            }
        }
    };
    for m in k.iter_mut() {
        unbalance(m);
    }
    for m in half.iter_mut() {
        unbalance(m);
    }
    Some(Phi { k, half })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scalar phi_k by their series (|z| small) or closed forms.
    fn phi_scalar(k: usize, z: f64) -> f64 {
        let mut e = z.exp();
        let mut fact = 1.0;
        for j in 0..k {
            // phi_{j+1} = (phi_j - 1/j!) / z
            e = (e - 1.0 / fact) / z;
            fact *= (j + 1) as f64;
        }
        e
    }

    #[test]
    fn diagonal_matrices_give_the_scalar_functions() {
        let zs = [-40.0, -3.1, -0.7, 0.3, 1.9, 6.0];
        let mut a = [[0.0; 7]; 7];
        for (i, z) in zs.iter().enumerate() {
            a[i][i] = *z;
        }
        a[6][6] = -12.5;
        let p = phi(&a).unwrap();
        for i in 0..7 {
            let z = a[i][i];
            for k in 0..N_PHI {
                let want = phi_scalar(k, z);
                let got = p.k[k][i][i];
                assert!(
                    (got - want).abs() <= 1e-11 * want.abs().max(1.0),
                    "phi_{k}({z}) = {got}, want {want}"
                );
            }
            for k in 0..N_PHI {
                let want = phi_scalar(k, z / 2.0);
                assert!((p.half[k][i][i] - want).abs() <= 1e-11 * want.abs().max(1.0));
            }
        }
    }

    #[test]
    fn an_oscillator_like_eq7_matches_its_closed_form() {
        // q' = w, w' = -k q - b w, badly scaled as eq. 7 is (k = 1e7): a 2x2 block in the 7x7,
        // against the exponential of the 2x2 block in closed form and phi_1 by quadrature
        let (kk, bb, h) = (9.0e6, 40.0, 1e-3);
        let mut a = [[0.0; 7]; 7];
        a[0][4] = h;
        a[4][0] = -kk * h;
        a[4][4] = -bb * h;
        let p = phi(&a).unwrap();
        // e^{A t} for the damped oscillator: eigenvalues -b/2 +- i wd
        let wd = (kk - bb * bb / 4.0).sqrt();
        let exp2 = |t: f64| {
            let (e, c, s) = ((-bb / 2.0 * t).exp(), (wd * t).cos(), (wd * t).sin());
            [
                [e * (c + bb / (2.0 * wd) * s), e * s / wd],
                [-kk * e * s / wd, e * (c - bb / (2.0 * wd) * s)],
            ]
        };
        let want = exp2(h);
        let idx = [0, 4];
        for r in 0..2 {
            for c in 0..2 {
                let got = p.k[0][idx[r]][idx[c]];
                let scale = want[r][c]
                    .abs()
                    .max([1.0, h, kk * h, 1.0][2 * r + c] * 1e-3);
                assert!(
                    (got - want[r][c]).abs() <= 1e-9 * scale,
                    "e^A[{r}][{c}] = {got}, want {}",
                    want[r][c]
                );
            }
        }
        // phi_1(A) = int_0^1 e^{A s} ds, by Simpson on 2000 intervals
        let n = 2000;
        for r in 0..2 {
            for c in 0..2 {
                let mut sum = 0.0;
                for i in 0..=n {
                    let w = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    sum += w * exp2(h * i as f64 / n as f64)[r][c];
                }
                let want = sum / (3.0 * n as f64);
                let got = p.k[1][idx[r]][idx[c]];
                let scale = [1.0, h, kk * h, 1.0][2 * r + c];
                assert!(
                    (got - want).abs() <= 1e-8 * scale,
                    "phi_1[{r}][{c}] = {got}, want {want}"
                );
            }
        }
    }

    #[test]
    fn a_full_matrix_satisfies_the_phi_recurrence() {
        // phi_k(A) A = phi_{k-1}(A) - I/(k-1)!  for a full, non-normal matrix
        let mut a = [[0.0; 7]; 7];
        let mut x = 0.37f64;
        for row in a.iter_mut() {
            for v in row.iter_mut() {
                x = (x * 3.7 + 0.11).fract();
                *v = 4.0 * (x - 0.5);
            }
        }
        let p = phi(&a).unwrap();
        let fact = [1.0, 1.0, 2.0, 6.0];
        for k in 1..N_PHI {
            let pa = mul(&p.k[k], &a);
            for i in 0..7 {
                for j in 0..7 {
                    let want = p.k[k - 1][i][j] - if i == j { 1.0 / fact[k - 1] } else { 0.0 };
                    assert!(
                        (pa[i][j] - want).abs() < 1e-11 * (1.0 + want.abs()),
                        "phi_{k} A - phi_{}: {} vs {want}",
                        k - 1,
                        pa[i][j]
                    );
                }
            }
        }
        assert!(phi(&[[f64::NAN; 7]; 7]).is_none());
    }
}
