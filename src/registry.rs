//! Building apprentices by name.

use crate::algorithms::{Rcal, TreeClassifier};
use crate::error::{Error, Result};
use crate::model::{Apprentice, parse_params};

/// The names [`build`] knows.
pub const ALGORITHMS: &[&str] = &["rcal", "boosted", "tree", "scirl", "re", "lspi"];

/// Make the algorithm `name` with its default parameters, overridden by `overrides` (a flat JSON
/// object of parameter names to values; an unknown name or a bad value is an error).
pub fn build(
    name: &str,
    overrides: &serde_json::Map<String, serde_json::Value>,
) -> Result<Box<dyn Apprentice>> {
    use crate::baselines::{LspiParams, RelativeEntropyParams, ScirlParams};
    match name {
        "rcal" | "boosted" => Ok(Box::new(Rcal::from_overrides(name, overrides)?)),
        "tree" => Ok(Box::new(TreeClassifier::from_overrides(overrides)?)),
        "scirl" => Ok(Box::new(parse_params::<ScirlParams>(name, overrides)?)),
        "re" => Ok(Box::new(parse_params::<RelativeEntropyParams>(
            name, overrides,
        )?)),
        "lspi" => Ok(Box::new(parse_params::<LspiParams>(name, overrides)?)),
        _ => Err(Error::Other(format!(
            "unknown algorithm `{name}` (known: {})",
            ALGORITHMS.join(", ")
        ))),
    }
}
