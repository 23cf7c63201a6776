//! Why an analysis refused its options or could not finish.

use crate::geometry::LayoutError;
use crate::model::ModelError;
use crate::scenario::ScenarioError;

/// Why an analysis refused its options or could not finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// An option (or a combination of options) out of its range. `option` names it as the
    /// command line does (`--error`, `--grid`, `t_min`, ...); the message says what is wrong.
    #[error("{message}")]
    InvalidOption {
        /// The option.
        option: String,
        /// What is wrong, naming the option and its value.
        message: String,
    },
    /// A layout the analysis made or was given is refused.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// A model the analysis made is refused.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A run of the scenario failed.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The progress callback asked the analysis to stop ([`super::par::Stoppable`]).
    #[error("the analysis was stopped by its caller")]
    Cancelled,
    /// One of the above, in a named part of the analysis (`nominal run`, `tendon 2 origin
    /// displaced`, ...).
    #[error("{context}: {source}")]
    In {
        /// The part of the analysis.
        context: String,
        /// The cause.
        source: Box<AnalysisError>,
    },
}

impl AnalysisError {
    pub(crate) fn option(option: impl Into<String>, message: String) -> AnalysisError {
        AnalysisError::InvalidOption {
            option: option.into(),
            message,
        }
    }

    pub(crate) fn context(self, context: impl Into<String>) -> AnalysisError {
        AnalysisError::In {
            context: context.into(),
            source: Box::new(self),
        }
    }
}
