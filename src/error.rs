//! The crate-wide error type.
//!
//! Each area has its own error enum whose variants name what was wrong (the state, the action,
//! the field, the parameter and its value); [`Error`] gathers them so that a caller who does not
//! care which area failed can use `?` throughout.

use crate::base::IoError;
use crate::baselines::BaselineError;
use crate::boosting::BoostError;
use crate::data::DataError;
use crate::experiments::ExperimentError;
use crate::learners::LearnerError;
use crate::mdp::MdpError;
use crate::params::ParamError;
use crate::solve::SolveError;

/// Any error raised by rcal.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An invalid MDP (in memory or in a file).
    #[error(transparent)]
    Mdp(#[from] MdpError),
    /// A built-in environment could not be made.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// A solver failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// An invalid dataset or demonstration file.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A weak learner could not fit its rows (or a learner model is invalid).
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// A policy table that does not fit its MDP.
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
    /// An out-of-range or non-finite parameter.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A boosting run failed.
    #[error(transparent)]
    Boost(#[from] BoostError),
    /// A baseline (LSPI, SCIRL, relative entropy, their features) failed.
    #[error(transparent)]
    Baseline(#[from] BaselineError),
    /// An invalid experiment, or output files that cannot be used.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// A count over its documented limit ([`crate::limits`]).
    #[error(transparent)]
    Limit(#[from] crate::limits::LimitError),
    /// A file that could not be read (or is over the size limit).
    #[error(transparent)]
    Read(#[from] crate::limits::ReadError),
    /// An output file that cannot be written safely ([`crate::outfile`]).
    #[error(transparent)]
    Output(#[from] crate::outfile::OutputError),
    /// A folder in use by another process ([`crate::lock`]).
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could not be read or written (the low layers' form of [`Error::Io`]).
    #[error(transparent)]
    File(#[from] IoError),
    /// A JSON document (a saved model, a configuration) could not be parsed or written.
    #[error("{context}: {source}")]
    Json {
        /// What was being read or written.
        context: String,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// Anything else, with its message.
    #[error("{0}")]
    Other(String),
}

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }
}
