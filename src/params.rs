//! Checked hyper-parameters.
//!
//! Parameters are plain structs with public fields and documented defaults; they are checked once,
//! when an algorithm is fitted, through [`ParamGuard::check`], so that no path reaches an
//! algorithm with an invalid value (the pattern of linfa's `ParamGuard`).

use crate::limits::number;

/// A parameter was out of range, non-finite or inconsistent with another.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid parameter `{name}` = {value}: {reason}")]
pub struct ParamError {
    /// The parameter's name, as the API and the command line spell it.
    pub name: String,
    /// The offending value, printed.
    pub value: String,
    /// What the value must be.
    pub reason: String,
}

impl ParamError {
    /// A new error for parameter `name` with value `value`.
    pub fn new(name: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Self {
        ParamError {
            name: name.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl From<crate::limits::LimitError> for ParamError {
    fn from(e: crate::limits::LimitError) -> Self {
        ParamError::new(
            e.what,
            e.value,
            format!("is over the limit of {}{}", e.limit, e.unit),
        )
    }
}

/// Parameters that can check themselves.
pub trait ParamGuard {
    /// `Ok(())` when every parameter is valid, else the first invalid one.
    fn check(&self) -> Result<(), ParamError>;
}

/// `Ok(())` if `value` is finite and `>= 0`.
pub fn non_negative(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            number(value),
            "must be a finite number >= 0",
        ))
    }
}

/// `Ok(())` if `value` is finite and `> 0`.
pub fn positive(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            number(value),
            "must be a finite number > 0",
        ))
    }
}

/// `Ok(())` if `value >= 1`.
pub fn at_least_one(name: &str, value: usize) -> Result<(), ParamError> {
    if value >= 1 {
        Ok(())
    } else {
        Err(ParamError::new(name, value, "must be at least 1"))
    }
}

/// `Ok(())` if `1 <= value <= max` (a count with a documented limit, see [`crate::limits`]).
pub fn count_at_most(name: &str, value: usize, max: usize) -> Result<(), ParamError> {
    at_least_one(name, value)?;
    if value <= max {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            value,
            format!("must be at most {max} (the limit)"),
        ))
    }
}

/// `Ok(())` if `gamma` is a discount factor in `[0, 1)`.
pub fn discount(name: &str, gamma: f64) -> Result<(), ParamError> {
    if gamma.is_finite() && (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(ParamError::new(name, number(gamma), "must be in [0, 1)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guards_reject_what_they_name() {
        assert!(non_negative("lambda", 0.0).is_ok());
        assert!(non_negative("lambda", -1.0).is_err());
        assert!(non_negative("lambda", f64::NAN).is_err());
        assert!(positive("ridge", 0.0).is_err());
        assert!(at_least_one("rounds", 0).is_err());
        assert!(discount("gamma", 1.0).is_err());
        assert!(discount("gamma", 0.99).is_ok());
        assert_eq!(
            positive("ridge", f64::NAN).unwrap_err().to_string(),
            "invalid parameter `ridge` = NaN: must be a finite number > 0"
        );
        assert_eq!(
            discount("gamma", 1e300).unwrap_err().to_string(),
            "invalid parameter `gamma` = 1e300: must be in [0, 1)"
        );
        assert!(count_at_most("rounds", 100_001, 100_000).is_err());
        assert!(count_at_most("rounds", 0, 100_000).is_err());
        assert!(count_at_most("rounds", 100_000, 100_000).is_ok());
        let e = positive("ridge", -2.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid parameter `ridge` = -2: must be a finite number > 0"
        );
    }
}
