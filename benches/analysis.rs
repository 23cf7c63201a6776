//! Criterion benchmarks of the analysis module: the force-closure workspace map of about
//! 1 million orientations (a 125^3 rotation-vector grid within |v| <= pi, eq. 8 at every point, all
//! cores, plus the flood fill of the part connected to home, section II.C), and one evaluation of the
//! layout optimizer's objective at its default grid.
//!
//! Run: `cargo bench --bench analysis`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use tendon_joint::analysis::no_progress;
use tendon_joint::analysis::optimize::{evaluate, OptimizeOptions};
use tendon_joint::analysis::workspace::WorkspaceGrid;
use tendon_joint::Layout;

fn workspace_map(c: &mut Criterion) {
    let layout = Layout::prototype();
    let samples = WorkspaceGrid::sample(&layout, 125, std::f64::consts::PI, None, &no_progress)
        .unwrap()
        .volumes()
        .samples;
    let mut g = c.benchmark_group("workspace");
    g.sample_size(10);
    g.throughput(Throughput::Elements(samples as u64));
    g.bench_function(
        format!("force-closure map + connected part, {samples} orientations (grid 125)"),
        |b| {
            b.iter(|| {
                WorkspaceGrid::sample(
                    black_box(&layout),
                    125,
                    std::f64::consts::PI,
                    None,
                    &no_progress,
                )
                .unwrap()
            })
        },
    );
    g.finish();
}

fn objective(c: &mut Criterion) {
    let layout = Layout::prototype();
    let opts = OptimizeOptions::default();
    let mut g = c.benchmark_group("optimize");
    g.sample_size(20);
    g.bench_function("one objective evaluation (grid 41, tilt <= 90 deg)", |b| {
        b.iter(|| evaluate(black_box(&layout), &opts))
    });
    g.finish();
}

criterion_group!(benches, workspace_map, objective);
criterion_main!(benches);
