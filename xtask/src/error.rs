//! Why `cargo xtask` failed, naming the file, the command or the scenario.

use std::path::PathBuf;
use tendon_joint::control::{ControlError, LoopError};
use tendon_joint::scenario::ScenarioError;
use tendon_joint::StepError;

#[derive(Debug, thiserror::Error)]
pub enum XtaskError {
    #[error("cannot run {cargo}: {source}")]
    Spawn {
        cargo: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cargo build --release -p tendon_joint_fmu --lib -p tendon_joint_cli --bin tendon-joint failed ({0})")]
    Build(std::process::ExitStatus),
    #[error("the built library {} is missing", .0.display())]
    MissingLibrary(PathBuf),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Zip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
    /// An entry of an FMU archive could not be started.
    #[error("{entry}: {source}")]
    ZipEntry {
        entry: String,
        #[source]
        source: zip::result::ZipError,
    },
    /// An entry of an FMU archive could not be written.
    #[error("{entry}: {source}")]
    Entry {
        entry: String,
        #[source]
        source: std::io::Error,
    },
    #[error("default experiment: {0}")]
    DefaultExperiment(#[source] StepError),
    #[error("paper sine: {0}")]
    PaperSine(#[source] ScenarioError),
    #[error("paper sine commands: {0}")]
    PaperSineCommands(#[source] ScenarioError),
    #[error(transparent)]
    Control(#[from] ControlError),
    #[error("servo loop: {0}")]
    ServoLoop(#[source] LoopError),
    #[error("usage: {0}")]
    Usage(&'static str),
}

impl XtaskError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> XtaskError {
        let path = path.into();
        move |source| XtaskError::Io { path, source }
    }
}
