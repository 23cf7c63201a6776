//! Fig. 5 of the paper: theta3 (roll about the link axis) driven through a sine wave with the
//! open-loop controller and no pretension (eqs. 1-2, section II.F; results in section III.A).
//!
//! Simulates the ideal model and the prototype conditions (gravity, dry friction with stiction;
//! values and reasoning in `examples/paper/mod.rs`), writes `fig5.csv`, `fig5.png` and
//! `fig5_table.md` to `--out` (default `target/experiments`) and prints the table of the paper's
//! statements beside ours. `--docs` also copies the plot to `docs/fig5.png`.
//!
//! Besides the rows shared with Fig. 4 (section III.A: "similar results were observed when theta3
//! was driven"), the table compares the paper's "the peak tracking error in theta3 is consistently
//! overestimated in simulation by about 3 deg" with the peak undershoot of our ideal model minus that
//! of our prototype conditions.
//!
//! ```text
//! cargo run --release --example fig5 -- --docs
//! ```

#[path = "paper/mod.rs"]
mod paper;

use clap::Parser;

fn main() {
    let cli = paper::Cli::parse();
    let result = paper::open_loop_experiment(
        "fig5",
        "Fig. 5: theta3 = 20 deg sin(2 pi 0.5 t), open loop, no pretension",
        2,
        &cli,
    )
    .and_then(|e| paper::publish(&e, &paper::rows(&e), &cli));
    if let Err(e) = result {
        eprintln!("fig5: {e}");
        std::process::exit(1);
    }
}
