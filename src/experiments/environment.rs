//! The MDPs an experiment runs on, and the demonstrations of one run.

use rand::RngCore;
use serde::{Deserialize, Serialize};

use super::config::{ExperimentConfig, ExperimentKind, fnv1a};
use crate::data::{Demonstrations, sample_trajectories};
use crate::env::{Garnet, GarnetParams, Highway};
use crate::error::{Error, Result};
use crate::mdp::SparseMdp;
use crate::policy::{DeterministicPolicy, UniformPolicy};
use crate::rng;
use crate::solve::Solution;

pub use crate::environment::Environment;

/// Stream tag of Garnet generation.
pub(crate) const TAG_MDP: u64 = 1;
/// Stream tag of the expert trajectories.
pub(crate) const TAG_EXPERT: u64 = 2;
/// Stream tag of the random-policy trajectories.
pub(crate) const TAG_RANDOM: u64 = 3;
/// Stream tag of an algorithm's own stream.
pub(crate) const TAG_FIT: u64 = 4;
/// The coordinate appended to the key of every data stream (expert and random-policy
/// trajectories) of a validation configuration ([`ExperimentConfig::validation`]): the test
/// datasets' keys have 5 coordinates, the validation datasets' 6, so no key is shared.
pub const VALIDATION: u64 = 1;

/// The random-stream keys (the coordinates given to [`rng::stream`](crate::rng::stream) with the
/// configuration's seed) of the demonstrations of run `(garnet, h_e, dataset)` of `config`: what
/// [`dataset`] draws from.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DatasetStreams {
    /// The expert trajectories `D_E`: `[2, family, garnet, h_e, dataset]`, plus
    /// [`VALIDATION`] on a validation configuration.
    pub expert: Vec<u64>,
    /// The random-policy trajectories, when `D_P` adds them: `[3, family, garnet, h_e, dataset]`,
    /// plus [`VALIDATION`] on a validation configuration.
    pub random: Option<Vec<u64>>,
}

/// The stream keys of the demonstrations of run `(garnet, h_e, dataset)` of `config` (`garnet` is
/// 0 on the Highway and `mdp`).
pub fn dataset_streams(
    config: &ExperimentConfig,
    garnet: usize,
    h_e: usize,
    dataset: usize,
) -> DatasetStreams {
    let key = |tag: u64| {
        let mut k = vec![
            tag,
            config.family(),
            garnet as u64,
            h_e as u64,
            dataset as u64,
        ];
        if config.validation {
            k.push(VALIDATION);
        }
        k
    };
    DatasetStreams {
        expert: key(TAG_EXPERT),
        random: config.adds_random().then(|| key(TAG_RANDOM)),
    }
}

/// One MDP with its expert already solved ([`Experiment::on_mdp`](super::Experiment::on_mdp)
/// solves it to check the criterion, and the runs reuse it).
pub(crate) struct SolvedMdp {
    pub(crate) mdp: SparseMdp,
    pub(crate) expert: Solution,
}

impl Environment for SolvedMdp {
    fn mdp(&self, _index: usize, _seed: u64) -> Result<SparseMdp> {
        Ok(self.mdp.clone())
    }

    fn solved_expert(&self, _index: usize, _seed: u64) -> Option<Solution> {
        Some(self.expert.clone())
    }
}

/// What identifies the `mdp` experiment's MDP in its configuration.
///
/// `hash` is the 64-bit FNV-1a hash (hex) of the MDP written as [`rcal-mdp/1`](crate::mdp::format)
/// by [`to_string`](crate::mdp::format::to_string), which gives the same bytes for the same MDP:
/// it changes with any transition, reward, feature or `gamma` (not with the file's layout), and
/// it is part of the configuration's id, so an output folder never mixes runs of two MDPs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MdpSource {
    /// The content hash, 16 hex digits.
    pub hash: String,
    /// `N_S`.
    pub num_states: usize,
    /// `N_A`.
    pub num_actions: usize,
    /// The file the MDP was read from, as given (`None` for an MDP made in code). Recorded in
    /// `config.json`, not part of the configuration's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
}

impl MdpSource {
    /// The identity of `mdp` (no file).
    pub fn of(mdp: &SparseMdp) -> Self {
        let text = crate::mdp::format::to_string(mdp);
        MdpSource {
            hash: format!("{:016x}", fnv1a(text.as_bytes())),
            num_states: mdp.num_states(),
            num_actions: mdp.num_actions(),
            path: None,
        }
    }

    /// The same, read from `path`.
    pub fn with_path(self, path: impl Into<String>) -> Self {
        MdpSource {
            path: Some(path.into()),
            ..self
        }
    }

    /// `Ok` when `mdp` is this MDP (same hash), else an error saying what changed.
    pub fn check(&self, mdp: &SparseMdp) -> Result<()> {
        let now = MdpSource::of(mdp);
        if now.hash == self.hash {
            return Ok(());
        }
        let from = self
            .path
            .as_deref()
            .map_or_else(String::new, |p| format!(" ({p})"));
        Err(Error::Other(format!(
            "the MDP{from} is not the configuration's: its content hash is {} ({} states, {} actions), the configuration's {} ({} states, {} actions); a changed MDP is another experiment: use another output folder",
            now.hash, now.num_states, now.num_actions, self.hash, self.num_states, self.num_actions
        )))
    }
}

/// The `mdp` experiment's MDP read again from its recorded file (for
/// [`Experiment::new`](super::Experiment::new)), checked against the recorded hash.
pub(crate) struct MdpFile {
    pub(crate) source: Option<MdpSource>,
    pub(crate) gamma: f64,
}

impl Environment for MdpFile {
    fn mdp(&self, _index: usize, _seed: u64) -> Result<SparseMdp> {
        let Some(source) = &self.source else {
            return Err(Error::Other(
                "the mdp experiment needs its MDP: start from ExperimentConfig::for_mdp".into(),
            ));
        };
        let Some(path) = &source.path else {
            return Err(Error::Other(
                "the mdp experiment's MDP was given in code, not read from a file: run it with Experiment::on_mdp".into(),
            ));
        };
        let mdp = crate::mdp::format::load(path)?;
        source.check(&mdp)?;
        with_gamma(mdp, self.gamma)
    }
}

/// A registered environment's MDPs at the configuration's `gamma` (what
/// [`Experiment::with_registry`](super::Experiment::with_registry) runs on).
pub(crate) struct AtGamma<E> {
    pub(crate) inner: E,
    pub(crate) gamma: f64,
}

impl<E: Environment> Environment for AtGamma<E> {
    fn mdp(&self, index: usize, seed: u64) -> Result<SparseMdp> {
        with_gamma(self.inner.mdp(index, seed)?, self.gamma)
    }

    fn solved_expert(&self, index: usize, seed: u64) -> Option<Solution> {
        // an expert solved at another discount is not this MDP's
        let expert = self.inner.solved_expert(index, seed)?;
        let own = self.inner.mdp(index, seed).ok()?.gamma();
        (own == self.gamma).then_some(expert)
    }
}

/// `mdp` at the configuration's `gamma` (unchanged when it is the MDP's own).
pub(crate) fn with_gamma(mdp: SparseMdp, gamma: f64) -> Result<SparseMdp> {
    if mdp.gamma() == gamma {
        Ok(mdp)
    } else {
        Ok(mdp.with_gamma(gamma)?)
    }
}

/// The paper's MDPs: the Highway (highway.md) at the configuration's `gamma`, or Garnet `g`
/// (garnet.md, with the configuration's generator parameters) generated from the seed
/// [`garnet_seed`](Self::garnet_seed)`(seed, g)`, the first `u64` of the stream `[1, g]`.
#[derive(Debug, Clone)]
pub struct StandardEnvironment {
    /// The experiment.
    pub experiment: ExperimentKind,
    /// The discount factor.
    pub gamma: f64,
    /// The Garnet generator's parameters (their `gamma` is replaced by `gamma`).
    pub garnet: GarnetParams,
}

impl StandardEnvironment {
    /// The environment of `config`.
    pub fn of(config: &ExperimentConfig) -> Self {
        StandardEnvironment {
            experiment: config.experiment,
            gamma: config.gamma,
            garnet: config.garnet.clone(),
        }
    }

    /// The seed Garnet `index` is generated from, under the experiment's `seed`.
    pub fn garnet_seed(seed: u64, index: usize) -> u64 {
        rng::stream(seed, &[TAG_MDP, index as u64]).next_u64()
    }
}

impl Environment for StandardEnvironment {
    fn mdp(&self, index: usize, seed: u64) -> Result<SparseMdp> {
        if self.experiment == ExperimentKind::Mdp {
            return Err(Error::Other(
                "the mdp experiment runs on an MDP of your own, not a standard one: run it with Experiment::on_mdp (or Experiment::new on a configuration with the MDP's file)".into(),
            ));
        }
        if self.experiment == ExperimentKind::Environment {
            return Err(Error::Other(
                "the experiment runs on a registered environment, not a standard one: run it with Experiment::with_registry on a registry that has it".into(),
            ));
        }
        if self.experiment.is_garnet() {
            let params = GarnetParams {
                gamma: self.gamma,
                ..self.garnet.clone()
            };
            Ok(Garnet::new(&params, Self::garnet_seed(seed, index))?.into_sparse())
        } else {
            Ok(Highway::new(self.gamma)?.sparse())
        }
    }
}

/// The demonstrations of run `(garnet, h_e, dataset)` of `config` on `mdp` with the expert
/// policy `expert`: exactly what the experiment feeds every algorithm at these coordinates.
///
/// `D_E`: `K_E` expert trajectories of length `h_e` (ids `0..K_E`), from the stream
/// `[2, family, garnet, h_e, dataset]`; on the `-random` experiments, `D_P` adds
/// `random_trajectories` uniform-policy trajectories of length `random_length` (ids from `K_E`),
/// from the stream `[3, family, garnet, h_e, dataset]`. `garnet` is 0 on the Highway (and on
/// `mdp`, which adds random trajectories when `random_trajectories` is not 0). A validation
/// configuration appends [`VALIDATION`] to both keys ([`dataset_streams`]).
pub fn dataset(
    config: &ExperimentConfig,
    mdp: &SparseMdp,
    expert: &DeterministicPolicy,
    garnet: usize,
    h_e: usize,
    dataset: usize,
) -> Result<Demonstrations> {
    if expert.num_states() != mdp.num_states() {
        return Err(Error::Other(format!(
            "the expert policy covers {} states, the MDP has {}",
            expert.num_states(),
            mdp.num_states()
        )));
    }
    let streams = dataset_streams(config, garnet, h_e, dataset);
    let mut rng = rng::stream(config.seed, &streams.expert);
    let expert_data =
        sample_trajectories(mdp, expert, config.expert_trajectories, h_e, 0, &mut rng);
    let extra = if let Some(key) = &streams.random {
        let mut rng = rng::stream(config.seed, key);
        let uniform = UniformPolicy {
            num_actions: mdp.num_actions(),
        };
        sample_trajectories(
            mdp,
            &uniform,
            config.random_trajectories,
            config.random_length,
            config.expert_trajectories,
            &mut rng,
        )
    } else {
        Vec::new()
    };
    Ok(Demonstrations::new(expert_data, extra)?)
}
