//! The options of the grower: the split [`Criterion`] and the growth rules ([`Growth`]).

use serde::{Deserialize, Serialize};

use crate::params::{ParamError, ParamGuard};

/// A split criterion, spelt `gini`, `entropy` or `squared-error` (kebab-case, like every name a
/// user types; the old `squared_error` is refused with a message naming the new spelling).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", try_from = "String")]
pub enum Criterion {
    /// Gini impurity `1 - sum_c p_c^2` (classification). The default.
    #[default]
    Gini,
    /// Entropy `-sum_c p_c ln p_c` (classification).
    Entropy,
    /// Weighted squared error around the mean (regression).
    SquaredError,
}

impl Criterion {
    /// The name, as the command line and saved parameters spell it.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Gini => "gini",
            Criterion::Entropy => "entropy",
            Criterion::SquaredError => "squared-error",
        }
    }

    /// Whether this is a classification criterion (gini, entropy).
    pub fn is_classification(self) -> bool {
        self != Criterion::SquaredError
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<String> for Criterion {
    type Error = ParamError;
    fn try_from(s: String) -> Result<Self, ParamError> {
        s.parse()
    }
}

impl std::str::FromStr for Criterion {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s {
            "gini" => Ok(Criterion::Gini),
            "entropy" => Ok(Criterion::Entropy),
            "squared-error" | "mse" => Ok(Criterion::SquaredError),
            "squared_error" => Err(ParamError::new(
                "criterion",
                s,
                "is now spelt `squared-error` (names are kebab-case)",
            )),
            _ => Err(ParamError::new(
                "criterion",
                s,
                "must be one of gini, entropy, squared-error",
            )),
        }
    }
}

/// How far a tree grows. Checked by [`ParamGuard::check`].
///
/// | field | default | requirement |
/// |---|---|---|
/// | `max_depth` | `None` (no cap) | `>= 1` when set; the root has depth 0, `1` is a stump |
/// | `min_samples_split` | 10 | `>= 2`; a node with fewer rows (by count) is a leaf |
/// | `min_samples_leaf` | 1 | `>= 1`; every leaf keeps at least this many rows (by count) |
/// | `min_weight_fraction_leaf` | 0 | in `[0, 0.5]`; every leaf keeps at least this fraction of the total weight of the fit's rows |
///
/// With `min_weight_fraction_leaf = f > 0` (scikit-learn's meaning), a node is split only when
/// its weight is at least `2 f W` (`W` the total weight of the rows the tree is fitted on), and
/// a split only when each side keeps at least `f W`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Growth {
    /// The maximum depth, `None` for no cap. Default `None`.
    pub max_depth: Option<usize>,
    /// The fewest rows a node needs to be split. Default 10.
    pub min_samples_split: usize,
    /// The fewest rows a leaf may hold. Default 1.
    pub min_samples_leaf: usize,
    /// The smallest fraction of the total row weight a leaf may hold. Default 0.
    pub min_weight_fraction_leaf: f64,
}

impl Default for Growth {
    fn default() -> Self {
        Growth {
            max_depth: None,
            min_samples_split: 10,
            min_samples_leaf: 1,
            min_weight_fraction_leaf: 0.0,
        }
    }
}

impl ParamGuard for Growth {
    fn check(&self) -> Result<(), ParamError> {
        if self.max_depth == Some(0) {
            return Err(ParamError::new(
                "max_depth",
                0,
                "must be at least 1 (or unset for no cap)",
            ));
        }
        if self.min_samples_split < 2 {
            return Err(ParamError::new(
                "min_samples_split",
                self.min_samples_split,
                "must be at least 2",
            ));
        }
        crate::params::at_least_one("min_samples_leaf", self.min_samples_leaf)?;
        let f = self.min_weight_fraction_leaf;
        if !(f.is_finite() && (0.0..=0.5).contains(&f)) {
            return Err(ParamError::new(
                "min_weight_fraction_leaf",
                f,
                "must be a number in [0, 0.5]",
            ));
        }
        Ok(())
    }
}
