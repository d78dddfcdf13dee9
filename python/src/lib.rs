//! `rcal._rcal`: the compiled half of the `rcal` Python package.
//!
//! A thin layer over the `rcal` crate's public API; the Python half (`python/rcal/`) gives it its
//! scikit-learn conventions. Every call that solves, fits or runs an experiment releases the GIL
//! (`Python::detach`), and every rcal error becomes a Python exception with the same one-line
//! message: `OSError` for a file that cannot be read or written, `ValueError` for everything else.
//!
//! | file | what it maps |
//! |---|---|
//! | `mdp.rs` | `TabularMDP` (dense or CSR input, the `rcal-mdp/1` format), the Highway, Garnets, solving, sampling, the criterion |
//! | `fit.rs` | algorithms by name and parameters (one `rcal::registry::Registry`: the built-ins and the learner `"python"`), fitted models |
//! | `learner.rs` | a Python estimator as rcal's `WeakLearner`, registered as `"python"` |
//! | `experiment.rs` | `rcal::experiments` |

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

mod experiment;
mod fit;
mod learner;
mod mdp;

/// An rcal error as a Python exception with the same message.
pub(crate) fn to_py(e: rcal::Error) -> PyErr {
    let message = e.to_string();
    if is_io(&e) {
        PyOSError::new_err(message)
    } else {
        PyValueError::new_err(message)
    }
}

/// Whether `e` is a file that could not be read or written: rcal's own I/O variant, or an area
/// error caused by one (`MdpError::Io`, a `ReadError::Io`, ...).
fn is_io(e: &rcal::Error) -> bool {
    use rcal::Error as E;
    if matches!(
        e,
        E::Io { .. }
            | E::File(_)
            | E::Mdp(rcal::mdp::MdpError::Io(_))
            | E::Data(rcal::data::DataError::Io(_))
            | E::Read(rcal::limits::ReadError::Io { .. })
            | E::Output(rcal::outfile::OutputError::Io { .. })
    ) {
        return true;
    }
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        if c.is::<rcal::base::IoError>() || c.is::<std::io::Error>() {
            return true;
        }
        cause = c.source();
    }
    false
}

/// A `ValueError` with `message`.
pub(crate) fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The extension module.
#[pymodule]
fn _rcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    mdp::register(m)?;
    fit::register(m)?;
    experiment::register(m)?;
    Ok(())
}
