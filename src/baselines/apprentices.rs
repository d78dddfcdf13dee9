//! The registered baselines `scirl`, `re` and `lspi`: flat, sweepable parameter structs that
//! are [`Apprentice`]s.

use rand::RngCore;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::ald::AldParams;
use super::irl::{IrlApprentice, TrueReward, lspi_on_reward};
use super::lspi::Lspi;
use super::relent::RelativeEntropy;
use super::scirl::Scirl;
use super::{DEFAULT_CUTOFF, FeatureKind, FeatureSpec};
use crate::data::Demonstrations;
use crate::error::Result;
use crate::mdp::Task;
use crate::model::{Apprentice, FittedModel};
use crate::params::{ParamError, ParamGuard};

fn default_nu() -> f64 {
    AldParams::default().nu
}

fn spec(kind: FeatureKind, nu: f64, cutoff: f64) -> FeatureSpec {
    FeatureSpec {
        kind,
        ald: AldParams { nu, cutoff },
    }
}

fn lspi(ridge: f64, tolerance: f64, iterations: usize) -> Lspi {
    Lspi {
        ridge,
        tolerance,
        max_iterations: iterations,
        ..Lspi::default()
    }
}

/// `scirl`: SCIRL, then LSPI on `D_P` with the learned reward `R(s) = theta . psi(s)`.
///
/// Every field is a parameter of [`build`](crate::registry::build), by the same name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScirlParams {
    /// Features of the reward (states) and of LSPI (pairs): `auto`, `onehot` or `gaussian`.
    /// Default `auto` (see [the module docs](super#features)).
    pub features: FeatureKind,
    /// ALD threshold of the Gaussian features, in `[0, 1)`. Default `1e-3`.
    pub nu: f64,
    /// Gaussian kernel cutoff, in `[0, 1)`. Default `1e-12`.
    pub cutoff: f64,
    /// LSPI's ridge, `>= 0`. Default `0.1`.
    pub ridge: f64,
    /// LSPI stops when `||w' - w|| <` this. Default `0.01`.
    pub lspi_tolerance: f64,
    /// LSPI's iteration cap. Default 50.
    pub lspi_iterations: usize,
    /// SCIRL's subgradient iterations. Default 40.
    pub iterations: usize,
    /// SCIRL's step scale (`step / (t + 1)`). Default 3.
    pub step: f64,
}

impl Default for ScirlParams {
    fn default() -> Self {
        let (s, l) = (Scirl::default(), Lspi::default());
        ScirlParams {
            features: FeatureKind::Auto,
            nu: default_nu(),
            cutoff: DEFAULT_CUTOFF,
            ridge: l.ridge,
            lspi_tolerance: l.tolerance,
            lspi_iterations: l.max_iterations,
            iterations: s.iterations,
            step: s.step,
        }
    }
}

impl ScirlParams {
    /// The composed algorithm these parameters describe.
    pub fn apprentice(&self) -> IrlApprentice<Scirl> {
        let features = spec(self.features, self.nu, self.cutoff);
        IrlApprentice {
            irl: Scirl {
                features,
                iterations: self.iterations,
                step: self.step,
            },
            features,
            lspi: lspi(self.ridge, self.lspi_tolerance, self.lspi_iterations),
        }
    }
}

impl ParamGuard for ScirlParams {
    fn check(&self) -> Result<(), ParamError> {
        let a = self.apprentice();
        a.irl.check()?;
        a.lspi.check().map_err(|e| lspi_names(e, "lspi_"))
    }
}

/// `re`: relative-entropy IRL, then LSPI on `D_P` with the learned reward
/// `R(s, a) = theta . phi(s, a)`.
///
/// Every field is a parameter of [`build`](crate::registry::build), by the same name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RelativeEntropyParams {
    /// Features of the reward and of LSPI: `auto`, `onehot` or `gaussian`. Default `auto`.
    pub features: FeatureKind,
    /// ALD threshold of the Gaussian features, in `[0, 1)`. Default `1e-3`.
    pub nu: f64,
    /// Gaussian kernel cutoff, in `[0, 1)`. Default `1e-12`.
    pub cutoff: f64,
    /// LSPI's ridge, `>= 0`. Default `0.1`.
    pub ridge: f64,
    /// LSPI stops when `||w' - w|| <` this. Default `0.01`.
    pub lspi_tolerance: f64,
    /// LSPI's iteration cap. Default 50.
    pub lspi_iterations: usize,
    /// Gradient-ascent iterations. Default 50.
    pub iterations: usize,
    /// Step scale (`step / (t + 1)`). Default 1.
    pub step: f64,
    /// The `l1` slack. Default `0.05`.
    pub eps: f64,
    /// Stop when the gradient's norm is below this. Default `0.01`.
    pub gradient_tolerance: f64,
}

impl Default for RelativeEntropyParams {
    fn default() -> Self {
        let (r, l) = (RelativeEntropy::default(), Lspi::default());
        RelativeEntropyParams {
            features: FeatureKind::Auto,
            nu: default_nu(),
            cutoff: DEFAULT_CUTOFF,
            ridge: l.ridge,
            lspi_tolerance: l.tolerance,
            lspi_iterations: l.max_iterations,
            iterations: r.iterations,
            step: r.step,
            eps: r.eps,
            gradient_tolerance: r.gradient_tolerance,
        }
    }
}

impl RelativeEntropyParams {
    /// The composed algorithm these parameters describe.
    pub fn apprentice(&self) -> IrlApprentice<RelativeEntropy> {
        let features = spec(self.features, self.nu, self.cutoff);
        IrlApprentice {
            irl: RelativeEntropy {
                features,
                iterations: self.iterations,
                step: self.step,
                eps: self.eps,
                gradient_tolerance: self.gradient_tolerance,
            },
            features,
            lspi: lspi(self.ridge, self.lspi_tolerance, self.lspi_iterations),
        }
    }
}

impl ParamGuard for RelativeEntropyParams {
    fn check(&self) -> Result<(), ParamError> {
        let a = self.apprentice();
        a.irl.check()?;
        a.lspi.check().map_err(|e| lspi_names(e, "lspi_"))
    }
}

/// `lspi`: LSPI on `D_P` labelled with the **true** reward ([`Task::true_rewards`]), a reference:
/// the best the LSPI step of the IRL baselines can do with the same data and features.
///
/// Every field is a parameter of [`build`](crate::registry::build), by the same name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LspiParams {
    /// LSPI's features: `auto`, `onehot` or `gaussian`. Default `auto`.
    pub features: FeatureKind,
    /// ALD threshold of the Gaussian features, in `[0, 1)`. Default `1e-3`.
    pub nu: f64,
    /// Gaussian kernel cutoff, in `[0, 1)`. Default `1e-12`.
    pub cutoff: f64,
    /// Ridge, `>= 0`. Default `0.1`.
    pub ridge: f64,
    /// Stop when `||w' - w|| <` this. Default `0.01`.
    pub tolerance: f64,
    /// Iteration cap. Default 50.
    pub iterations: usize,
}

impl Default for LspiParams {
    fn default() -> Self {
        let l = Lspi::default();
        LspiParams {
            features: FeatureKind::Auto,
            nu: default_nu(),
            cutoff: DEFAULT_CUTOFF,
            ridge: l.ridge,
            tolerance: l.tolerance,
            iterations: l.max_iterations,
        }
    }
}

impl LspiParams {
    fn parts(&self) -> (FeatureSpec, Lspi) {
        (
            spec(self.features, self.nu, self.cutoff),
            lspi(self.ridge, self.tolerance, self.iterations),
        )
    }
}

impl ParamGuard for LspiParams {
    fn check(&self) -> Result<(), ParamError> {
        let (f, l) = self.parts();
        f.check()?;
        l.check()
    }
}

/// Rename LSPI's parameter names as the flat struct spells them.
fn lspi_names(mut e: ParamError, prefix: &str) -> ParamError {
    if e.name != "ridge" {
        e.name = format!("{prefix}{}", e.name);
    }
    e
}

fn to_json<T: Serialize>(p: &T) -> Value {
    serde_json::to_value(p).unwrap_or(Value::Null)
}

/// The `Apprentice` of an IRL parameter struct: check, run its IRL + LSPI composition, record the
/// parameters.
macro_rules! irl_apprentice {
    ($params:ty, $name:literal) => {
        impl Apprentice for $params {
            fn name(&self) -> &str {
                $name
            }
            fn parameters(&self) -> Value {
                to_json(self)
            }
            fn fit(
                &self,
                task: &Task<'_>,
                demos: &Demonstrations,
                rng: &mut dyn RngCore,
            ) -> Result<FittedModel> {
                self.check()?;
                let mut model = self.apprentice().fit(task, demos, rng)?;
                model.parameters = self.parameters();
                Ok(model)
            }
        }
    };
}

irl_apprentice!(ScirlParams, "scirl");
irl_apprentice!(RelativeEntropyParams, "re");

impl Apprentice for LspiParams {
    fn name(&self) -> &str {
        "lspi"
    }
    fn parameters(&self) -> Value {
        to_json(self)
    }
    fn fit(
        &self,
        task: &Task<'_>,
        demos: &Demonstrations,
        _rng: &mut dyn RngCore,
    ) -> Result<FittedModel> {
        self.check()?;
        demos.validate(task.num_states(), task.num_actions())?;
        let (features, lspi) = self.parts();
        let scorer = lspi_on_reward(task, demos, &TrueReward::of(task), &features, &lspi)?;
        Ok(FittedModel::new(
            self.name(),
            self.parameters(),
            task,
            Box::new(scorer),
        ))
    }
}
