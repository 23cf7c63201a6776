//! The parts of the `tendon-joint` command-line tool that other programs share: the plots (also
//! drawn by the paper's experiments, `examples/fig4.rs` .. `fig6.rs`) and the progress bars.

pub mod plot;
pub mod progress;
