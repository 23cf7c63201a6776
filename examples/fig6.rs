//! Fig. 6 of the paper: visual servoing (eq. 12, section II.E) while theta1, then theta3, is driven
//! through a sine wave (results in section III.B).
//!
//! For each driven angle, four closed-loop runs of [`tendon_joint::control::run_visual_servo`]
//! (plant steps of 1 ms, tracker frames at 20 Hz, the paper's gains Kp = 0.95, Ki = 0.131 / 1.01 per s,
//! integral saturated at -0.25 mm s, no pretension): the servo on the ideal model with an exact
//! tracker; and under the prototype conditions (gravity, dry friction, see `examples/paper/mod.rs`)
//! the open loop, the servo with an exact tracker, and the servo with the paper's tracker noise
//! (0.24 deg for theta1/theta2, 1.07 deg for theta3, as 2 sigma; [`tendon_joint::control::tracker`]).
//! The angles plotted and measured are the plant's true angles (the paper's Fig. 6 shows the
//! tracker's readings, which include its noise). `--latency` sets the tracker latency (default 0 s;
//! the paper gives none), `--seed` the noise seed.
//!
//! Writes `fig6.csv`, `fig6.png` and `fig6_table.md` to `--out` (default `target/experiments`);
//! `--docs` also copies the plot to `docs/fig6.png`.
//!
//! ```text
//! cargo run --release --example fig6 -- --docs
//! cargo run --release --example fig6 -- --latency 0.02 --out target/experiments/latency20ms
//! ```

#[path = "paper/mod.rs"]
mod paper;

use clap::Parser;

fn main() {
    let cli = paper::Cli::parse();
    let result =
        paper::servo_experiment(&cli).and_then(|e| paper::publish(&e, &paper::rows(&e), &cli));
    if let Err(e) = result {
        eprintln!("fig6: {e}");
        std::process::exit(1);
    }
}
