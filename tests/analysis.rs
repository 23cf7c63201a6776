//! Property and consistency tests of `tendon_joint::analysis`: the workspace grid against an
//! independent Monte-Carlo estimate, its connected component, the tilt cone, the layout optimizer
//! and the sensitivity analysis (the CLI's handling of bad input is tested in cli/tests/analysis.rs).

use nalgebra::Rotation3;
use tendon_joint::analysis::optimize::{evaluate, optimize, parameters, OptimizeOptions};
use tendon_joint::analysis::sensitivity::{analyse, error_along, SensitivityOptions};
use tendon_joint::analysis::workspace::{
    in_workspace, monte_carlo_fraction, tilt_cone, tilt_roll, ConeOptions, WorkspaceGrid,
};
use tendon_joint::analysis::{no_progress, SplitMix64};
use tendon_joint::geometry::layout::Point;
use tendon_joint::scenario::{Reference, Scenario};
use tendon_joint::statics::force_closure;
use tendon_joint::{Layout, Model, Vec3};

const PI: f64 = std::f64::consts::PI;

fn six_tendons() -> Layout {
    Layout::symmetric(
        0.0125,
        6,
        110f64.to_radians(),
        45f64.to_radians(),
        35f64.to_radians(),
    )
    .expect("valid layout")
}

/// The Haar-weighted grid fraction agrees with uniform random orientations (quaternions from 4-D
/// Gaussians, a different sampling and no weights). Tolerance: 4 standard errors of the Monte-Carlo
/// estimate plus 0.01 for the grid (cells of 2 pi / 61 = 5.9 deg, boundary cells counted whole).
#[test]
fn grid_fraction_matches_monte_carlo() {
    for layout in [Layout::prototype(), six_tendons()] {
        let grid = WorkspaceGrid::sample(&layout, 61, PI, None, &no_progress).unwrap();
        let v = grid.volumes();
        let (p, se) = monte_carlo_fraction(&layout, 200_000, 7, None);
        assert!(
            (v.feasible_fraction - p).abs() < 4.0 * se + 0.01,
            "N = {}: grid {} vs Monte Carlo {p} +/- {se}",
            layout.len(),
            v.feasible_fraction
        );
        assert!(v.feasible_fraction > 0.0 && v.feasible_fraction < 1.0);
    }
}

/// With a tilt limit the workspace is inside the available set, whose Haar fraction is
/// `(1 - cos a) / 2`, checked here against the grid's own weights by Monte Carlo.
#[test]
fn tilt_limit_bounds_the_workspace() {
    let layout = Layout::prototype();
    let a = 40f64.to_radians();
    let v = WorkspaceGrid::sample(&layout, 61, a, None, &no_progress)
        .unwrap()
        .volumes();
    assert!((v.available_fraction - (1.0 - a.cos()) / 2.0).abs() < 1e-15);
    assert!(v.feasible_fraction <= v.available_fraction + 0.005);
    let mut rng = SplitMix64::new(3);
    let m = 100_000;
    let mut inside = 0;
    for _ in 0..m {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            rng.normal(),
            rng.normal(),
            rng.normal(),
            rng.normal(),
        ));
        if q.to_rotation_matrix()[(0, 0)] >= a.cos() {
            inside += 1;
        }
    }
    let p = inside as f64 / m as f64;
    assert!((p - v.available_fraction).abs() < 4.0 * (p * (1.0 - p) / m as f64).sqrt());
}

/// The connected part contains home, lies inside the workspace, every cell of it has force closure
/// by an independent call, and every connected cell but home has a connected face-neighbour.
#[test]
fn connected_component_contains_home_and_is_a_subset() {
    for layout in [Layout::prototype(), six_tendons()] {
        let g = WorkspaceGrid::sample(&layout, 41, PI, None, &no_progress).unwrap();
        let n = g.size();
        let c = n / 2;
        assert!(g.cell(c, c, c).2, "home is connected");
        let v = g.volumes();
        assert!(v.home_feasible);
        assert!(v.connected_samples <= v.feasible_samples);
        assert!(v.connected_fraction <= v.feasible_fraction);
        let mut counted = 0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let (sampled, feasible, connected) = g.cell(i, j, k);
                    let rot = Rotation3::new(g.rotation_vector(i, j, k));
                    if sampled {
                        assert_eq!(feasible, force_closure(&layout, &rot));
                    }
                    if !connected {
                        continue;
                    }
                    counted += 1;
                    assert!(feasible);
                    if (i, j, k) != (c, c, c) {
                        let nb = [
                            (i.wrapping_sub(1), j, k),
                            (i + 1, j, k),
                            (i, j.wrapping_sub(1), k),
                            (i, j + 1, k),
                            (i, j, k.wrapping_sub(1)),
                            (i, j, k + 1),
                        ];
                        assert!(nb
                            .iter()
                            .any(|&(a, b, d)| a < n && b < n && d < n && g.cell(a, b, d).2));
                    }
                }
            }
        }
        assert_eq!(counted, v.connected_samples);
    }
}

/// Random orientations inside the reported tilt cone (any roll of the range) all have force
/// closure; the cone is narrower with a wider roll range.
#[test]
fn tilt_cone_interior_has_force_closure() {
    let layout = Layout::prototype();
    let opts = ConeOptions::default();
    let cone = tilt_cone(&layout, &opts, None).unwrap().expect("a cone");
    assert!(cone > 10f64.to_radians() && cone < PI);
    let mut rng = SplitMix64::new(11);
    // sample well inside: 0.95 of the cone, so the between-ray gaps (5 deg apart) do not matter much
    for _ in 0..20_000 {
        let alpha = 0.95 * cone * rng.uniform();
        let beta = 2.0 * PI * rng.uniform();
        let rho = opts.roll * (2.0 * rng.uniform() - 1.0);
        assert!(
            in_workspace(&layout, &tilt_roll(alpha, beta, rho), None),
            "alpha {alpha} beta {beta} rho {rho}"
        );
    }
    let wide = tilt_cone(
        &layout,
        &ConeOptions {
            roll: 40f64.to_radians(),
            ..opts
        },
        None,
    )
    .unwrap();
    assert!(wide.is_none_or(|w| w <= cone));
    // tilt_roll: the link axis is tilted by alpha
    let r = tilt_roll(0.3, 1.0, 0.7);
    assert!(((r * Vec3::x()).dot(&Vec3::x()) - 0.3f64.cos()).abs() < 1e-12);
}

fn small_opts(seed: u64) -> OptimizeOptions {
    OptimizeOptions {
        generations: 12,
        population: 8,
        grid: 21,
        seed,
        ..OptimizeOptions::default()
    }
}

/// The optimizer returns a valid layout that respects every constraint, scores at least as well as
/// the prototype on its own objective (re-evaluated independently), and is reproducible by seed.
#[test]
fn optimizer_result_is_valid_better_and_reproducible() {
    let start = Layout::prototype();
    let opts = small_opts(5);
    let res = optimize(&start, &opts, &no_progress).unwrap();
    let best = &res.best;
    let text = best.to_toml_string();
    let back = Layout::from_toml_str(&text).expect("the result is a valid layout");
    assert_eq!(back.len(), 4);
    let e = evaluate(best, &opts);
    assert!(e.feasible, "{:?}", e.violations);
    assert!(e.singularity_margin_home >= opts.min_singularity_margin);
    assert!(e.tension_ratio_home <= opts.max_tension_ratio);
    let e0 = evaluate(&start, &opts);
    assert!(e0.feasible, "the prototype meets the default constraints");
    assert!(
        e.objective >= e0.objective,
        "{} < {}",
        e.objective,
        e0.objective
    );
    assert_eq!(e, res.best_eval);
    for (o, i) in best.origins().iter().zip(best.insertions()) {
        let op = (o.x / best.radius()).acos();
        let ip = (i.x / best.radius()).acos();
        assert!(op >= opts.origin_polar.0 - 1e-9 && op <= opts.origin_polar.1 + 1e-9);
        assert!(ip >= opts.insertion_polar.0 - 1e-9 && ip <= opts.insertion_polar.1 + 1e-9);
        assert!(o.x < 0.0 && i.x > 0.0, "socket side and distal side");
    }
    // origin 1 keeps its azimuth (the contract's frame: x-y plane through origin 1)
    assert!((parameters(best)[1] - parameters(&start)[1]).abs() < 1e-9);
    assert!(best.origins()[0].z.abs() < 1e-12);
    assert_eq!(res.history.len(), opts.generations);
    assert!(res.history.windows(2).all(|w| w[1] >= w[0]));
    let again = optimize(&start, &opts, &no_progress).unwrap();
    assert_eq!(&again.best, best, "same seed, same layout");
}

/// Invalid options are refused with the option's name.
#[test]
fn optimizer_refuses_bad_options() {
    let bad = OptimizeOptions {
        origin_polar: (80f64.to_radians(), 120f64.to_radians()),
        ..OptimizeOptions::default()
    };
    let e = optimize(&Layout::prototype(), &bad, &no_progress).unwrap_err();
    assert!(e.to_string().contains("--origin-polar"), "{e}");
    let bad = OptimizeOptions {
        grid: 40,
        ..OptimizeOptions::default()
    };
    assert!(bad.validate().unwrap_err().to_string().contains("--grid"));
}

fn short_sine() -> Scenario {
    Scenario {
        reference: Reference::Sine {
            axis: 0,
            amplitude: 20f64.to_radians(),
            frequency: 0.5,
        },
        duration: 1.0,
        dt: 1e-3,
        t_min: 5.0,
    }
}

/// No layout error, no trajectory error: the displaced plant is the nominal plant.
#[test]
fn zero_error_gives_zero_trajectory_error() {
    let model = Model::prototype();
    let opts = SensitivityOptions {
        error: 0.0,
        scenario: short_sine(),
        directions: 3,
        refine: 0,
        ..SensitivityOptions::default()
    };
    let rep = analyse(&model, &opts, &no_progress).unwrap();
    assert_eq!(rep.points.len(), 8);
    for p in &rep.points {
        assert_eq!(p.max_error_rad, 0.0, "{p:?}");
        assert_eq!(p.rms_error_rad, 0.0);
        assert!(p.slack.is_empty());
    }
}

/// The worst direction found is at least as bad as displacing the point along each coordinate axis
/// (projected on the sphere's tangent plane), and errors grow with the displacement.
#[test]
fn worst_direction_beats_axis_directions() {
    let model = Model::prototype();
    let opts = SensitivityOptions {
        error: 1e-3,
        scenario: short_sine(),
        directions: 8,
        refine: 6,
        ..SensitivityOptions::default()
    };
    let rep = analyse(&model, &opts, &no_progress).unwrap();
    let worst = rep.points[rep.worst].max_error_rad;
    assert!(worst > 0.0);
    assert!(rep.points.iter().all(|p| p.max_error_rad <= worst));
    for (idx, which) in [(0, Point::Origin), (1, Point::Insertion)] {
        let found = rep.points[idx].max_error_rad;
        // the search keeps the best of the directions it tried
        assert!(rep.points[idx]
            .direction_errors_rad
            .iter()
            .all(|e| *e <= found));
        for axis in [Vec3::x(), Vec3::y(), Vec3::z()] {
            let Ok(e) = error_along(&model, &opts, 0, which, &axis) else {
                continue; // the axis is normal to the sphere there
            };
            assert!(
                e <= found * (1.0 + 1e-6),
                "{which:?} along {axis:?}: {e} > {found}"
            );
        }
    }
    let half = SensitivityOptions {
        error: 0.5e-3,
        ..opts
    };
    let rep_half = analyse(&model, &half, &no_progress).unwrap();
    assert!(rep_half.points[rep_half.worst].max_error_rad < worst);
}

/// Wrench feasibility shrinks the workspace monotonically in t_max, every wrench-feasible pose has
/// force closure, and the tensions it implies really are within the bounds and balance the load
/// plus gravity (checked with the moment arms directly).
#[test]
fn tension_bounds_give_nested_workspaces() {
    use tendon_joint::analysis::workspace::TensionBounds;
    use tendon_joint::geometry::kinematics::moment_arms;
    use tendon_joint::statics::min_pretension;
    let layout = Layout::prototype();
    let p = tendon_joint::Params::prototype();
    let bounds = |t_max: f64| TensionBounds {
        t_min: 1.0,
        t_max,
        load: Vec3::new(0.0, 0.02, -0.01),
        link_mass: p.link_mass,
        com: p.com,
        gravity: p.gravity,
    };
    let (loose, tight) = (bounds(50.0), bounds(8.0));
    let gl = WorkspaceGrid::sample(&layout, 31, PI, Some(&loose), &no_progress).unwrap();
    let gt = WorkspaceGrid::sample(&layout, 31, PI, Some(&tight), &no_progress).unwrap();
    let n = gl.size();
    let mut feasible_tight = 0;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let (_, fl, _) = gl.cell(i, j, k);
                let (_, ft, _) = gt.cell(i, j, k);
                assert!(!ft || fl, "tight bounds feasible where loose are not");
                if !ft {
                    continue;
                }
                feasible_tight += 1;
                let rot = Rotation3::new(gt.rotation_vector(i, j, k));
                assert!(force_closure(&layout, &rot));
                let load = tight.load + (rot * tight.com).cross(&(tight.gravity * tight.link_mass));
                let t = min_pretension(&layout, &rot, tight.t_min, &load).unwrap();
                let a = moment_arms(&layout, &rot);
                let residual = a * nalgebra::DVector::from_vec(t.clone()) + load;
                assert!(residual.norm() < 1e-9, "{residual:?}");
                assert!(t
                    .iter()
                    .all(|v| *v >= tight.t_min - 1e-9 && *v <= tight.t_max));
            }
        }
    }
    assert!(feasible_tight > 0);
    assert!(gt.volumes().feasible_fraction < gl.volumes().feasible_fraction);
    let bad = TensionBounds {
        t_max: 0.5,
        ..tight
    };
    assert!(
        WorkspaceGrid::sample(&layout, 31, PI, Some(&bad), &no_progress)
            .unwrap_err()
            .to_string()
            .contains("t_max")
    );
}

/// The grid's Haar weights against sets of known measure: rotations by at most b have Haar
/// fraction `(b - sin b) / pi`, and link axes tilted by at most a have `(1 - cos a) / 2`. The
/// tolerance 0.01 covers the boundary cells of a 61^3 grid (5.9 deg spacing).
#[test]
fn grid_haar_weights_match_known_measures() {
    for b in [0.5f64, 1.5, 2.5] {
        let g =
            WorkspaceGrid::sample_with(61, PI, &|r: &Rotation3<f64>| r.angle() <= b, &no_progress)
                .unwrap();
        let v = g.volumes();
        let exact = (b - b.sin()) / PI;
        assert!(
            (v.feasible_fraction - exact).abs() < 0.01,
            "b {b}: {} vs {exact}",
            v.feasible_fraction
        );
        assert_eq!(
            v.connected_samples, v.feasible_samples,
            "a ball is connected"
        );
    }
    for a in [0.4f64, 1.2, 2.0] {
        let g =
            WorkspaceGrid::sample_with(61, a, &|_: &Rotation3<f64>| true, &no_progress).unwrap();
        let v = g.volumes();
        assert!(
            (v.feasible_fraction - v.available_fraction).abs() < 0.01,
            "a {a}: {} vs {}",
            v.feasible_fraction,
            v.available_fraction
        );
    }
    // two balls apart are two components: only the one around home is connected
    let far = Rotation3::new(Vec3::new(0.0, 2.0, 0.0));
    let g = WorkspaceGrid::sample_with(
        61,
        PI,
        &|r: &Rotation3<f64>| r.angle() <= 0.5 || r.angle_to(&far) <= 0.5,
        &no_progress,
    )
    .unwrap();
    let v = g.volumes();
    assert!((v.connected_fraction - (0.5 - 0.5f64.sin()) / PI).abs() < 0.005);
    assert!((v.feasible_fraction - 2.0 * (0.5 - 0.5f64.sin()) / PI).abs() < 0.01);
}

/// Within the mechanical tilt limit the connected fraction converges with the grid: 41^3 and 81^3
/// agree to 0.005 of SO(3) for the prototype (its connected part is 7.4 % of SO(3)).
#[test]
fn connected_fraction_converges_with_tilt_limit() {
    let layout = Layout::prototype();
    let f = |n| {
        WorkspaceGrid::sample(&layout, n, 90f64.to_radians(), None, &no_progress)
            .unwrap()
            .volumes()
    };
    let (a, b) = (f(41), f(81));
    assert!(
        (a.connected_fraction - b.connected_fraction).abs() < 0.005,
        "{a:?} {b:?}"
    );
    assert!(b.connected_fraction <= b.feasible_fraction && b.feasible_fraction <= 0.5);
}
