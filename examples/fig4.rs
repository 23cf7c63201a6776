//! Fig. 4 of the paper: theta1 driven through a sine wave with the open-loop controller and no
//! pretension (eqs. 1-2 alone, section II.F; results in section III and III.A).
//!
//! Simulates the ideal model and the prototype conditions (gravity, dry friction with stiction;
//! values and reasoning in `examples/paper/mod.rs`), writes `fig4.csv`, `fig4.png` and
//! `fig4_table.md` to `--out` (default `target/experiments`) and prints the table of the paper's
//! statements beside ours. `--docs` also copies the plot to `docs/fig4.png`.
//!
//! ```text
//! cargo run --release --example fig4 -- --docs
//! ```

#[path = "paper/mod.rs"]
mod paper;

use clap::Parser;

fn main() {
    let cli = paper::Cli::parse();
    let result = paper::open_loop_experiment(
        "fig4",
        "Fig. 4: theta1 = 20 deg sin(2 pi 0.5 t), open loop, no pretension",
        0,
        &cli,
    )
    .and_then(|e| paper::publish(&e, &paper::rows(&e), &cli));
    if let Err(e) = result {
        eprintln!("fig4: {e}");
        std::process::exit(1);
    }
}
