//! Errors of the calibration: every one names the file, line, option or parameter at fault.

use crate::{ModelError, StepError};

/// Why a calibration step was refused.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is malformed at `line` (from 1; 0 = the file as a whole).
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The line (from 1), 0 for the whole file.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An option or a parameter is out of range.
    #[error("{name}: {message}")]
    Option {
        /// The option or parameter (`--duration`, `offsets`, `h3`, ...).
        name: String,
        /// What is wrong.
        message: String,
    },
    /// The parameters do not make a valid model.
    #[error("parameters: {0}")]
    Model(#[from] ModelError),
    /// The simulation of the recording failed at `time` (s).
    #[error("simulating the recording at t = {time} s: {source}")]
    Step {
        /// Recording time (s).
        time: f64,
        /// The integrator's error.
        source: StepError,
    },
    /// The statics (inverse kinematics, pretension, equilibrium) failed at `time` (s).
    #[error("at t = {time} s: {message}")]
    Statics {
        /// Time (s).
        time: f64,
        /// What failed.
        message: String,
    },
}

impl CalibrationError {
    /// An out-of-range option or parameter.
    pub fn option(name: &str, message: impl Into<String>) -> CalibrationError {
        CalibrationError::Option {
            name: name.to_string(),
            message: message.into(),
        }
    }
}

/// The text of `path`, or an error naming it.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, CalibrationError> {
    std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
        path: path.display().to_string(),
        source,
    })
}
