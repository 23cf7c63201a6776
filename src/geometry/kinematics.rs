//! Tendon kinematics (paper section II.A, eqs. 1-2, 4-5; Appendix I).
//!
//! All functions take the orientation as `R` (M to F). Lengths in m, angles in rad.

use crate::geometry::layout::Layout;
use crate::geometry::rotation::{angle_rate_matrix, rotation_from_angles};
use crate::Vec3;
use nalgebra::{Matrix3xX, Rotation3};

/// The geometry of one tendon at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonGeometry {
    /// Arc angle `phi_n` between `R I_n` and `O_n` (rad), eq. 13.
    pub phi: f64,
    /// `sin(phi_n) = |R I_n x O_n| / r^2`: 0 at a singularity (section II.B).
    pub sin_phi: f64,
    /// Arc length on the ball `L_n = r phi_n` (m), eq. 1.
    pub arc_length: f64,
    /// Unit torque direction `u_n = (R I_n x O_n)/|R I_n x O_n|` in F (zero at a singularity).
    pub direction: Vec3,
    /// `R I_n` in F (m).
    pub insertion_f: Vec3,
}

/// Coefficients of `Q(z) = (atan(y)/y - 1)/z`, `z = y^2`, on `0 <= y <= tan(pi/8)`: a weighted
/// least-squares fit on 400 Chebyshev nodes, in 50-digit arithmetic, of the relative error of
/// `atan(y) = y (1 + z Q(z))` (largest there 3.7e-17, a third of an ulp). Printed with 17
/// significant digits, as the fit gave them.
#[allow(clippy::excessive_precision)]
const ATAN_Q: [f64; 10] = [
    -3.333_333_333_333_001e-1,
    1.999_999_999_906_213_2e-1,
    -1.428_571_419_337_301e-1,
    1.111_110_658_583_805_7e-1,
    -9.090_781_004_487_849e-2,
    7.690_050_350_453_658e-2,
    -6.640_978_676_645_641e-2,
    5.691_851_840_917_154e-2,
    -4.357_253_738_852_81e-2,
    2.123_880_364_848_641e-2,
];

/// The angle `atan2(sin, cos)` (rad) of an arc on the ball (eq. 1), from its sine and cosine
/// times any common positive factor (finite): every arc length of the library goes through it.
///
/// Two half-angle steps bring the angle to a quarter of a quadrant, where a polynomial holds to a
/// third of an ulp: `phi = 2 atan(x)`, `x = sin/(rho + cos)` (or `pi - 2 atan(sin/(rho - cos))`
/// when `cos < 0`, so that nothing cancels), then `atan(x) = 2 atan(y)`, `y = x/(1 + sqrt(1 +
/// x^2))`, `0 <= |y| <= tan(pi/8)`. Within 4 ulp of the correctly rounded value (measured against
/// glibc's atan2 over 400,000 angles in the tests), and about a third of the instructions of glibc's `atan2`, which
/// the compiler cannot inline and which took half of a held 1 ms step (callgrind).
#[inline(always)]
pub fn arc_angle(sin: f64, cos: f64) -> f64 {
    let rho = (sin * sin + cos * cos).sqrt();
    if !(rho > 1e-150 && rho < 1e150) {
        // zero, NaN, or so small or large that the squares lose it
        return sin.atan2(cos);
    }
    let x = sin / (rho + cos.abs());
    let y = x / (1.0 + (1.0 + x * x).sqrt());
    let z = y * y;
    let mut q = ATAN_Q[9];
    for c in ATAN_Q[..9].iter().rev() {
        q = q * z + c;
    }
    let a = 4.0 * (y + y * (z * q));
    if cos >= 0.0 {
        a
    } else {
        std::f64::consts::PI.copysign(sin) - a
    }
}

/// Geometry of tendon `n` (from 0) at orientation `rot`.
///
/// `phi_n = atan2(|R I_n x O_n|, R I_n . O_n)`, which equals the contract's
/// `acos(clamp(R I_n . O_n / r^2, -1, 1))` and keeps full precision near 0 and pi.
#[inline]
pub fn tendon_geometry(layout: &Layout, rot: &Rotation3<f64>, n: usize) -> TendonGeometry {
    let r = layout.radius();
    let o = &layout.origins()[n];
    let a = rot * layout.insertions()[n];
    let w = a.cross(o);
    let wn = w.norm();
    let phi = arc_angle(wn, a.dot(o));
    TendonGeometry {
        phi,
        sin_phi: wn / (r * r),
        arc_length: r * phi,
        direction: if wn > 0.0 { w / wn } else { Vec3::zeros() },
        insertion_f: a,
    }
}

/// Arc lengths `L_n = r acos(R I_n/r . O_n/r)` (m), eq. 1.
pub fn arc_lengths(layout: &Layout, rot: &Rotation3<f64>) -> Vec<f64> {
    (0..layout.len())
        .map(|n| tendon_geometry(layout, rot, n).arc_length)
        .collect()
}

/// Rest lengths `L0_n = L_n(R = identity)` (m): the paper's `Li_n`, eq. 2.
pub fn rest_lengths(layout: &Layout) -> Vec<f64> {
    arc_lengths(layout, &Rotation3::identity())
}

/// Inverse kinematics: actuator positions `h_n = L0_n - L_n(R)` (m) for inextensible tendons, eq. 2.
/// A pull is positive.
pub fn actuator_positions(layout: &Layout, rot: &Rotation3<f64>) -> Vec<f64> {
    let l0 = rest_lengths(layout);
    arc_lengths(layout, rot)
        .iter()
        .zip(&l0)
        .map(|(l, l0)| l0 - l)
        .collect()
}

/// The moment-arm matrix `A(R) = [r u_1 ... r u_N]` (3 x N, m), in F.
///
/// `tau = A t` is the torque of tensions t on the ball (normalised eq. 3; eq. 6) and
/// `dh/dt = A^T omega` while the tendons are taut (eq. 5 in terms of omega).
pub fn moment_arms(layout: &Layout, rot: &Rotation3<f64>) -> Matrix3xX<f64> {
    let r = layout.radius();
    Matrix3xX::from_iterator(
        layout.len(),
        (0..layout.len()).flat_map(|n| {
            let u = tendon_geometry(layout, rot, n).direction * r;
            [u.x, u.y, u.z]
        }),
    )
}

/// The tendon Jacobian `P(theta) = dh/dtheta = E(theta)^T A` (3 x N, m/rad), eq. 4, for the
/// contract's angles `theta = [theta1, theta2, theta3]` (rad). `dh/dt = P^T dtheta/dt` (eq. 5) and
/// `P t` are the generalised torques of tensions t conjugate to theta (eq. 6).
pub fn tendon_jacobian(layout: &Layout, theta: [f64; 3]) -> Matrix3xX<f64> {
    let rot = rotation_from_angles(theta);
    angle_rate_matrix(theta).transpose() * moment_arms(layout, &rot)
}

/// The singularity margin `min_n sin(phi_n)` (dimensionless, section II.B): 0 when some tendon's
/// origin, insertion and the centre are collinear.
pub fn singularity_margin(layout: &Layout, rot: &Rotation3<f64>) -> f64 {
    (0..layout.len())
        .map(|n| tendon_geometry(layout, rot, n).sin_phi)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::arc_angle;

    /// The distance in units in the last place between two finite doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn arc_angle_is_atan2_within_four_ulp() {
        // every quadrant, near 0, pi/2 and pi, at the scales the layouts give (r^2 ~ 1e-4 m^2)
        // and far from them; against std's atan2 (glibc, correctly rounded in practice)
        let mut worst = 0;
        let mut x = 0.123_456_789f64;
        for k in 0..400_000 {
            x = (x * 9.876_543_21 + 0.314_159).fract();
            let phi = if k % 4 == 0 {
                // near 0 and pi, where the arcs of a straight or a folded tendon are
                x * 1e-6
                    + if k % 8 == 0 {
                        0.0
                    } else {
                        std::f64::consts::PI - 2e-6
                    }
            } else {
                (x - 0.5) * 2.0 * std::f64::consts::PI
            };
            let scale = [1e-4, 1.0, 3.7e3, 2e-9][k % 4];
            let (s, c) = (scale * phi.sin(), scale * phi.cos());
            let want = s.atan2(c);
            let got = arc_angle(s, c);
            if want == 0.0 {
                assert_eq!(got, 0.0);
                continue;
            }
            assert_eq!(got.signum(), want.signum(), "({s}, {c})");
            let u = ulps(got, want);
            assert!(
                u <= 4,
                "arc_angle({s}, {c}) = {got}, atan2 = {want}: {u} ulp"
            );
            worst = worst.max(u);
        }
        assert!(worst >= 1, "the comparison must see rounding");
        // the exact values and the edges
        assert_eq!(arc_angle(0.0, 1.0), 0.0);
        assert_eq!(arc_angle(0.0, 0.0), 0.0);
        assert!(ulps(arc_angle(1.0, 0.0), std::f64::consts::FRAC_PI_2) <= 4);
        assert_eq!(arc_angle(0.0, -2.0), std::f64::consts::PI);
        assert!(arc_angle(f64::NAN, 1.0).is_nan());
        assert!(ulps(arc_angle(1e-200, 1e-200), std::f64::consts::FRAC_PI_4) <= 1);
    }
}
