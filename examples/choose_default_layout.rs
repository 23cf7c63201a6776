//! How the default (prototype) layout was chosen.
//!
//! The paper gives the prototype's ball (25 mm) and 4 tendons, but not its origins and insertions.
//! We search the symmetric family of [`Layout::symmetric`] (origins on a circle of the socket side,
//! insertions on a circle of the distal side, alternately twisted in azimuth) and keep the layout
//! whose worst force-closure margin along the three required sweeps (+/-30 deg about y, +/-30 deg
//! about z, +/-20 deg about x, one axis at a time) is largest, among layouts whose singularity margin
//! stays above 0.2 along the same sweeps.
//!
//! Run: `cargo run --release --example choose_default_layout`

use tendon_joint::geometry::kinematics::singularity_margin;
use tendon_joint::geometry::layout::{
    PROTOTYPE_INSERTION_POLAR_DEG, PROTOTYPE_ORIGIN_POLAR_DEG, PROTOTYPE_RADIUS,
    PROTOTYPE_TWIST_DEG,
};
use tendon_joint::geometry::rotation::rotation_from_angles;
use tendon_joint::statics::{closure_margin, require_closure_at_home};
use tendon_joint::Layout;

/// The sweeps the default layout must cover: (axis index in theta, limit in deg).
const SWEEPS: [(usize, f64); 3] = [(0, 30.0), (1, 30.0), (2, 20.0)];

/// Worst closure margin and worst singularity margin over the sweeps, sampled every 0.5 deg.
fn score(layout: &Layout) -> (f64, f64) {
    let mut worst_closure = f64::INFINITY;
    let mut worst_sing = f64::INFINITY;
    for (axis, limit) in SWEEPS {
        let steps = (2.0 * limit / 0.5) as i32;
        for k in 0..=steps {
            let a = (-limit + 0.5 * k as f64).to_radians();
            let mut theta = [0.0; 3];
            theta[axis] = a;
            let rot = rotation_from_angles(theta);
            worst_closure = worst_closure.min(closure_margin(layout, &rot));
            worst_sing = worst_sing.min(singularity_margin(layout, &rot));
        }
    }
    (worst_closure, worst_sing)
}

/// Origins stay at least 10 deg below the equator (the socket's rim must hold the ball), insertions
/// at least 10 deg above it.
const ORIGIN_POLAR: (i32, i32) = (100, 170);
const INSERTION_POLAR: (i32, i32) = (10, 80);
const TWIST: (i32, i32) = (5, 85);

/// Best (closure, singularity, origin polar, insertion polar, twist) on a grid of `step` deg within
/// `centre +/- half` (clipped to the bounds above).
fn search(
    step: i32,
    centre: Option<(i32, i32, i32)>,
    half: i32,
) -> Option<(f64, f64, i32, i32, i32)> {
    let range = |bounds: (i32, i32), c: Option<i32>| match c {
        Some(c) => ((c - half).max(bounds.0), (c + half).min(bounds.1)),
        None => bounds,
    };
    let (o0, o1) = range(ORIGIN_POLAR, centre.map(|c| c.0));
    let (i0, i1) = range(INSERTION_POLAR, centre.map(|c| c.1));
    let (t0, t1) = range(TWIST, centre.map(|c| c.2));
    let mut best: Option<(f64, f64, i32, i32, i32)> = None;
    for op in (o0..=o1).step_by(step as usize) {
        for ip in (i0..=i1).step_by(step as usize) {
            for tw in (t0..=t1).step_by(step as usize) {
                let Ok(layout) = Layout::symmetric(
                    PROTOTYPE_RADIUS,
                    4,
                    (op as f64).to_radians(),
                    (ip as f64).to_radians(),
                    (tw as f64).to_radians(),
                ) else {
                    continue;
                };
                if require_closure_at_home(&layout).is_err() {
                    continue;
                }
                let (c, s) = score(&layout);
                if s < 0.2 || c <= 0.0 {
                    continue;
                }
                if best.is_none_or(|b| c > b.0) {
                    best = Some((c, s, op, ip, tw));
                }
            }
        }
    }
    best
}

fn main() {
    let coarse = search(5, None, 0).expect("some layout covers the sweeps");
    println!(
        "best on the 5-deg grid: origin polar {} deg, insertion polar {} deg, twist {} deg (worst closure margin {:.4})",
        coarse.2, coarse.3, coarse.4, coarse.0
    );
    let (c, s, op, ip, tw) = search(1, Some((coarse.2, coarse.3, coarse.4)), 5).expect("refined");
    println!("best on the 1-deg grid around it: origin polar {op} deg, insertion polar {ip} deg, twist {tw} deg");
    println!("  worst closure margin over the sweeps {c:.4}, worst singularity margin {s:.4}");
    let proto = Layout::prototype();
    let (pc, ps) = score(&proto);
    println!(
        "built-in prototype: origin polar {PROTOTYPE_ORIGIN_POLAR_DEG} deg, insertion polar {PROTOTYPE_INSERTION_POLAR_DEG} deg, twist {PROTOTYPE_TWIST_DEG} deg"
    );
    println!("  worst closure margin over the sweeps {pc:.4}, worst singularity margin {ps:.4}");
    let home = closure_margin(&proto, &nalgebra::Rotation3::identity());
    println!("  closure margin at home {home:.4}");
}
