//! The library's errors as Python exceptions, with the library's message: `ValueError` for bad
//! input (the message names the variable, parameter or tendon), `RuntimeError` where valid input
//! met a numerical failure (no convergence, an unstable equilibrium, a step that cannot meet its
//! tolerance), `OSError` for files, and `KeyboardInterrupt` for a run stopped by Ctrl-C.

use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::{PyErr, PyResult};
use tj::analysis::AnalysisError;
use tj::control::{ControlError, LoopError};
use tj::files::{LayoutFileError, LayoutTextError};
use tj::scenario::ScenarioError;
use tj::statics::StaticsError;
use tj::{LayoutError, ModelError, StepError};

/// Which Python exception an error becomes.
#[derive(Clone, Copy)]
pub enum Kind {
    /// `ValueError`: the input is refused.
    Value,
    /// `RuntimeError`: valid input, and the computation failed.
    Runtime,
    /// `OSError`: a file could not be read or written.
    Os,
    /// `KeyboardInterrupt`: stopped by the caller.
    Interrupt,
}

/// An error of the library, classified.
pub trait Classify: std::fmt::Display {
    /// The exception it becomes.
    fn kind(&self) -> Kind;
}

/// The Python exception of a library error.
pub fn to_py<E: Classify>(e: E) -> PyErr {
    let msg = e.to_string();
    match e.kind() {
        Kind::Value => PyValueError::new_err(msg),
        Kind::Runtime => PyRuntimeError::new_err(msg),
        Kind::Os => PyOSError::new_err(msg),
        Kind::Interrupt => PyKeyboardInterrupt::new_err(msg),
    }
}

/// `result.py()?`: a library result as a Python result.
pub trait IntoPyResult<T> {
    /// The Python exception of the error, if any.
    fn py(self) -> PyResult<T>;
}

impl<T, E: Classify> IntoPyResult<T> for Result<T, E> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// A `ValueError` with this message.
pub fn bad(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

macro_rules! value_errors {
    ($($t:ty),*) => {$(
        impl Classify for $t {
            fn kind(&self) -> Kind {
                Kind::Value
            }
        }
    )*};
}
value_errors!(LayoutError, LayoutTextError, ModelError, ControlError);

impl Classify for LayoutFileError {
    fn kind(&self) -> Kind {
        match self {
            LayoutFileError::Io { .. } => Kind::Os,
            _ => Kind::Value,
        }
    }
}

impl Classify for StaticsError {
    fn kind(&self) -> Kind {
        match self {
            StaticsError::NotConverged { .. } | StaticsError::Unstable { .. } => Kind::Runtime,
            _ => Kind::Value,
        }
    }
}

impl Classify for StepError {
    fn kind(&self) -> Kind {
        match self {
            StepError::StepTooSmall { .. } | StepError::TooManySteps { .. } => Kind::Runtime,
            _ => Kind::Value,
        }
    }
}

impl Classify for ScenarioError {
    fn kind(&self) -> Kind {
        match self {
            ScenarioError::Statics { source, .. } => source.kind(),
            ScenarioError::Step { source, .. } => source.kind(),
            ScenarioError::Bad(_) => Kind::Value,
            ScenarioError::Cancelled { .. } => Kind::Interrupt,
        }
    }
}

impl Classify for AnalysisError {
    fn kind(&self) -> Kind {
        match self {
            AnalysisError::Scenario(e) => e.kind(),
            AnalysisError::Cancelled => Kind::Interrupt,
            AnalysisError::In { source, .. } => source.kind(),
            _ => Kind::Value,
        }
    }
}

impl Classify for LoopError {
    fn kind(&self) -> Kind {
        match self {
            LoopError::Plant { source, .. } => source.kind(),
            _ => Kind::Value,
        }
    }
}
