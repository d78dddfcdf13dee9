//! The configuration of an experiment: which protocol, how many of everything, which algorithms
//! with which parameters, which sweeps, and the seed.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::ExperimentError;
use super::environment::MdpSource;
use crate::env::GarnetParams;
use crate::limits;
use crate::mdp::SparseMdp;
use crate::params::{self, ParamError, ParamGuard};

/// The four experiments of the paper (section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ExperimentKind {
    /// The Highway with `D_P = D_E` (paper figure 1).
    #[serde(rename = "highway")]
    Highway,
    /// The Highway with 100 random-policy trajectories added to `D_P` (figure 2).
    #[serde(rename = "highway-random")]
    HighwayRandom,
    /// Structured Garnets with `D_P = D_E` (figures 3 and 4).
    #[serde(rename = "garnet")]
    Garnet,
    /// Structured Garnets with random trajectories added to `D_P` (figures 5 and 6).
    #[serde(rename = "garnet-random")]
    GarnetRandom,
    /// The protocol on an MDP of your own ([`ExperimentConfig::for_mdp`], `rcal experiment mdp
    /// --mdp FILE.json`): `D_P = D_E`, plus `random_trajectories` uniform-policy trajectories when
    /// that is not 0.
    #[serde(rename = "mdp")]
    Mdp,
    /// The protocol on an environment of your own, registered by name
    /// ([`Registry::environment`](crate::registry::Registry::environment),
    /// [`ExperimentConfig::for_environment`], `rcal experiment NAME` from a binary whose
    /// registry has it): its MDPs `0..garnets`, `D_P = D_E`, plus `random_trajectories`
    /// uniform-policy trajectories when that is not 0. [`ExperimentConfig::environment`] names
    /// it.
    #[serde(rename = "environment")]
    Environment,
}

/// What identifies a registered environment in an experiment's configuration: its name and its
/// options (every field of its type, defaults included, as the registry reports them). Both are
/// part of the configuration's id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSource {
    /// The name it is registered under.
    pub name: String,
    /// Its options.
    #[serde(default)]
    pub options: Map<String, Value>,
}

impl ExperimentKind {
    /// The paper's four experiments, in its order (the `mdp` experiment, on an MDP of your own, is
    /// [`ExperimentKind::Mdp`]).
    pub const ALL: [ExperimentKind; 4] = [
        ExperimentKind::Highway,
        ExperimentKind::HighwayRandom,
        ExperimentKind::Garnet,
        ExperimentKind::GarnetRandom,
    ];

    /// Every experiment known by name: the paper's four and `mdp` (a registered environment is
    /// known by its own name).
    pub const BUILT_IN: [ExperimentKind; 5] = [
        ExperimentKind::Highway,
        ExperimentKind::HighwayRandom,
        ExperimentKind::Garnet,
        ExperimentKind::GarnetRandom,
        ExperimentKind::Mdp,
    ];

    /// The name, as the command line and the output files spell it.
    pub fn name(self) -> &'static str {
        match self {
            ExperimentKind::Highway => "highway",
            ExperimentKind::HighwayRandom => "highway-random",
            ExperimentKind::Garnet => "garnet",
            ExperimentKind::GarnetRandom => "garnet-random",
            ExperimentKind::Mdp => "mdp",
            ExperimentKind::Environment => "environment",
        }
    }

    /// `true` on the Garnet experiments (a family of MDPs), `false` on the Highway (one MDP).
    pub fn is_garnet(self) -> bool {
        matches!(self, ExperimentKind::Garnet | ExperimentKind::GarnetRandom)
    }

    /// `true` when random-policy trajectories are always added to `D_P` (the `-random`
    /// experiments; on `mdp`, [`ExperimentConfig::adds_random`] says).
    pub fn adds_random(self) -> bool {
        matches!(
            self,
            ExperimentKind::HighwayRandom | ExperimentKind::GarnetRandom
        )
    }

    /// The environment family of a built-in experiment: 0 for the Highway, 1 for Garnets, 2 for
    /// `mdp` (a registered environment's is [`ExperimentConfig::family`]).
    fn family(self) -> u64 {
        match self {
            ExperimentKind::Mdp => 2,
            _ => u64::from(self.is_garnet()),
        }
    }

    /// A stable code of a built-in experiment, for random-stream coordinates.
    fn code(self) -> u64 {
        match self {
            ExperimentKind::Highway => 0,
            ExperimentKind::HighwayRandom => 1,
            ExperimentKind::Garnet => 2,
            ExperimentKind::GarnetRandom => 3,
            ExperimentKind::Mdp => 4,
            ExperimentKind::Environment => 5,
        }
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ExperimentKind {
    type Err = ExperimentError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ExperimentKind::BUILT_IN
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ExperimentError::UnknownExperiment {
                name: s.to_string(),
                known: ExperimentKind::BUILT_IN.map(|k| k.name()).to_vec(),
            })
    }
}

/// The size of an experiment: a fast first look, or the paper's full protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Small enough for CI and a first look: 3 `H_E` values, 10 datasets on the Highway,
    /// 3 Garnets x 5 datasets.
    Quick,
    /// The full protocol: 100 datasets (and 100 Garnets), the whole `H_E` grid.
    Paper,
}

impl Preset {
    /// The name, as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Quick => "quick",
            Preset::Paper => "paper",
        }
    }
}

impl FromStr for Preset {
    type Err = ExperimentError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "quick" => Ok(Preset::Quick),
            "paper" => Ok(Preset::Paper),
            _ => Err(ExperimentError::Invalid(format!(
                "unknown preset `{s}` (known: quick, paper)"
            ))),
        }
    }
}

/// The `H_E` grid of the Highway experiments (protocol.md; the paper's figures give no numbers).
pub const HIGHWAY_HORIZONS: [usize; 7] = [5, 10, 20, 30, 50, 70, 100];
/// The `H_E` grid of the Garnet experiments (protocol.md).
pub const GARNET_HORIZONS: [usize; 6] = [10, 25, 50, 100, 200, 400];
/// The algorithms of the paper's comparison, plus the plain classification tree.
pub const DEFAULT_ALGORITHMS: [&str; 5] = ["rcal", "boosted", "tree", "scirl", "re"];

/// One swept parameter: a key of the algorithms' parameters and the values it takes.
///
/// Several sweeps make a grid (every combination). A sweep applies to the selected algorithms
/// whose parameters contain the key (see the [module docs](super)); the others run once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The parameter's name, as the algorithm's `parameters()` spell it (`lambda`, `rounds`).
    pub key: String,
    /// The values, in order; JSON values (`0.1`, `30`, `null`, `"gini"`).
    pub values: Vec<Value>,
}

impl Sweep {
    /// A sweep of `key` over `values`.
    pub fn new(key: impl Into<String>, values: Vec<Value>) -> Self {
        Sweep {
            key: key.into(),
            values,
        }
    }
}

impl FromStr for Sweep {
    type Err = ExperimentError;
    /// `key=v1,v2,...`, each value read as JSON when it parses (`0.1`, `30`, `null`, `true`) and
    /// as a string otherwise (`gini`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (key, values) = parse_assignment(s, "--sweep")?;
        let values = values
            .split(',')
            .map(|v| parse_value(v.trim(), s))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Sweep::new(key, values))
    }
}

/// Split `key=value`, with a message naming `flag` on a malformed input.
pub fn parse_assignment<'a>(s: &'a str, flag: &str) -> Result<(&'a str, &'a str), ExperimentError> {
    match s.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() && !v.trim().is_empty() => Ok((k.trim(), v.trim())),
        _ => Err(ExperimentError::Invalid(format!(
            "{flag} `{s}`: expected KEY=VALUE{}",
            if flag == "--sweep" { ",VALUE,..." } else { "" }
        ))),
    }
}

/// A command-line value as JSON: a JSON literal when it parses, else a string.
pub fn parse_value(v: &str, whole: &str) -> Result<Value, ExperimentError> {
    if v.is_empty() {
        return Err(ExperimentError::Invalid(format!("`{whole}`: empty value")));
    }
    match serde_json::from_str(v) {
        Ok(value) => Ok(value),
        // `NaN`, `inf`, `1e400`: numbers JSON cannot hold, named as what they are.
        Err(_) => match v.parse::<f64>().ok().and_then(crate::limits::non_finite) {
            Some(kind) => Err(ExperimentError::Invalid(format!(
                "`{whole}`: {v} is {kind}, not a finite number"
            ))),
            None => Ok(Value::String(v.to_string())),
        },
    }
}

/// A share of the runs: shard `index` of `count` (1-based, `1 <= index <= count`).
///
/// Runs go to shards by a hash of their identity (experiment coordinates, algorithm, swept
/// values), a deterministic partition independent of the thread count and of the other shards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, from 1.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl Shard {
    /// Every run (shard 1 of 1).
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Shard `index` of `count`, checked.
    pub fn new(index: usize, count: usize) -> Result<Self, ExperimentError> {
        if count == 0 || index == 0 || index > count {
            return Err(ExperimentError::Invalid(format!(
                "shard {index}/{count}: shards are numbered 1/N to N/N, with N >= 1"
            )));
        }
        Ok(Shard { index, count })
    }

    /// `true` when the run with identity hash `hash` is in this shard.
    pub(crate) fn contains(&self, hash: u64) -> bool {
        hash % self.count as u64 == (self.index - 1) as u64
    }
}

impl Default for Shard {
    fn default() -> Self {
        Shard::ALL
    }
}

impl FromStr for Shard {
    type Err = ExperimentError;
    /// `I/N`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            ExperimentError::Invalid(format!(
                "shard `{s}`: expected I/N with 1 <= I <= N (for example 2/8)"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse().map_err(|_| bad())?;
        let n = n.trim().parse().map_err(|_| bad())?;
        Shard::new(i, n)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Everything that decides an experiment's numbers. Two runs of the same configuration give the
/// same `runs.jsonl` lines (but for `seconds`), whatever the threads, shards or restarts.
///
/// Start from [`ExperimentConfig::preset`] and change fields; [`check`](ParamGuard::check) runs
/// when the experiment starts. Defaults (protocol.md), as set by the presets:
///
/// | field | quick | paper |
/// |---|---|---|
/// | `datasets` (`K`) | 10 (Highway), 5 (Garnets) | 100 |
/// | `garnets` (`G`; 1 on the Highway) | 3 | 100 |
/// | `horizons` (Highway) | 5, 20, 50 | 5, 10, 20, 30, 50, 70, 100 |
/// | `horizons` (Garnets) | 10, 50, 200 | 10, 25, 50, 100, 200, 400 |
/// | `algorithms` | rcal, boosted, tree, scirl, re | the same |
/// | `expert_trajectories` (`K_E`) | 5 on the Highway, 1 on Garnets | the same |
/// | `random_trajectories`, `random_length` | 100, 10 | 100, 10 |
/// | `gamma` | 0.99 | 0.99 |
/// | `garnet` | `GarnetParams::default()` (all drawn) | the same |
/// | `seed` | 0 | 0 |
///
/// `overrides`, `sweeps` and `algorithm_overrides` start empty, `validation` is `false`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Which experiment.
    pub experiment: ExperimentKind,
    /// `K`: datasets per `H_E` (and per Garnet), `>= 1`.
    pub datasets: usize,
    /// `G`: Garnets, `>= 1`; must be 1 on the Highway (one MDP).
    pub garnets: usize,
    /// The `H_E` grid: expert trajectory lengths, each `>= 1`, no repeats.
    pub horizons: Vec<usize>,
    /// The algorithms, by [`build`](crate::registry::build) name, no repeats.
    pub algorithms: Vec<String>,
    /// Parameter overrides, applied to every selected algorithm that has the parameter (at least
    /// one must).
    pub overrides: Map<String, Value>,
    /// Swept parameters (a grid when several).
    pub sweeps: Vec<Sweep>,
    /// The seed every random stream derives from.
    pub seed: u64,
    /// `K_E`: expert trajectories per dataset, `>= 1`.
    pub expert_trajectories: usize,
    /// Random-policy trajectories added to `D_P` by the `-random` experiments, `>= 1`.
    pub random_trajectories: usize,
    /// Their length, `>= 1`.
    pub random_length: usize,
    /// The discount factor of the MDPs, in `[0, 1)` (on Garnets it replaces `garnet.gamma`).
    pub gamma: f64,
    /// The Garnet generator's parameters (Garnet experiments only). Default: every draw random,
    /// as in the paper (garnet.md); fix some (`actions`, `dims`, `sizes`, `branching`, `sigma`,
    /// `rewarded_states`) to run the protocol on a family of Garnets of your choice.
    pub garnet: GarnetParams,
    /// The `mdp` experiment's MDP: its content hash (part of the [`id`](Self::id)), sizes and
    /// file; `None` on the paper's experiments (and then not written, so their ids are
    /// unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mdp: Option<MdpSource>,
    /// The registered environment of [`ExperimentKind::Environment`]: its name and options
    /// (part of the [`id`](Self::id)); `None` on the other experiments (and then not written,
    /// so their ids are unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub environment: Option<EnvironmentSource>,
    /// `true` for the validation datasets of [`Tune`](super::Tune): every data stream's key, and
    /// the algorithms' own streams', gets the coordinate [`VALIDATION`](super::VALIDATION) appended (see
    /// [`dataset_streams`](super::dataset_streams)), so the datasets are disjoint from the test
    /// datasets (`false`) on the same MDPs (the Garnet draws do not change). Default `false`, and
    /// then not written, so the ids of the test configurations are unchanged.
    #[serde(default, skip_serializing_if = "is_false")]
    pub validation: bool,
    /// Parameter overrides of one algorithm each (its name to its parameters), applied after
    /// `overrides` to that algorithm only: the settings [`Tune`](super::Tune) chose. Every name
    /// must be among `algorithms`, and a key may not also be in `overrides` or swept. Default
    /// empty, and then not written.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub algorithm_overrides: BTreeMap<String, Map<String, Value>>,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl ExperimentConfig {
    /// The configuration of `experiment` under `preset` (table above).
    pub fn preset(experiment: ExperimentKind, preset: Preset) -> Self {
        let garnet = experiment.is_garnet();
        let horizons = match (garnet, preset) {
            (false, Preset::Quick) => vec![5, 20, 50],
            (false, Preset::Paper) => HIGHWAY_HORIZONS.to_vec(),
            (true, Preset::Quick) => vec![10, 50, 200],
            (true, Preset::Paper) => GARNET_HORIZONS.to_vec(),
        };
        // The quick Garnet preset has 5 datasets: its first Garnets (shared with the paper
        // preset) are large (16,200 and 20,160 states under seed 0, where the mean over the 100
        // is about 2,000), and SCIRL and RE cost about a second per run there with random
        // trajectories.
        let (datasets, garnets) = match (preset, garnet) {
            (Preset::Quick, false) => (10, 1),
            (Preset::Quick, true) => (5, 3),
            (Preset::Paper, _) => (100, 100),
        };
        ExperimentConfig {
            experiment,
            datasets,
            garnets: if garnet { garnets } else { 1 },
            horizons,
            algorithms: DEFAULT_ALGORITHMS.iter().map(|s| s.to_string()).collect(),
            overrides: Map::new(),
            sweeps: Vec::new(),
            seed: 0,
            expert_trajectories: if garnet { 1 } else { 5 },
            random_trajectories: 100,
            random_length: 10,
            gamma: 0.99,
            garnet: GarnetParams::default(),
            mdp: None,
            environment: None,
            validation: false,
            algorithm_overrides: BTreeMap::new(),
        }
    }

    /// The `mdp` experiment on `mdp` under `preset`: the Highway's sizes (`K`, the `H_E` grid,
    /// `K_E = 5`), the MDP's own `gamma`, no random trajectories (set `random_trajectories` to
    /// add some), and the MDP's [`MdpSource`] (its content hash, no file). Run it with
    /// [`Experiment::on_mdp`](super::Experiment::on_mdp).
    pub fn for_mdp(mdp: &SparseMdp, preset: Preset) -> Self {
        ExperimentConfig {
            gamma: mdp.gamma(),
            random_trajectories: 0,
            mdp: Some(MdpSource::of(mdp)),
            ..ExperimentConfig::preset(ExperimentKind::Mdp, preset)
        }
    }

    /// The protocol on the environment registered as `name` with `options` (as the registry
    /// reports them: [`Registry::make_environment`](crate::registry::Registry::make_environment))
    /// under `preset`: the Highway's sizes (`K`, the `H_E` grid, `K_E = 5`), one MDP (set
    /// `garnets` to run on MDPs `0..garnets`), `gamma = 0.99` (the MDPs are run at the
    /// configuration's `gamma`), no random trajectories (set `random_trajectories` to add
    /// some). Run it with [`Experiment::with_registry`](super::Experiment::with_registry).
    pub fn for_environment(
        name: impl Into<String>,
        options: Map<String, Value>,
        preset: Preset,
    ) -> Self {
        ExperimentConfig {
            random_trajectories: 0,
            environment: Some(EnvironmentSource {
                name: name.into(),
                options,
            }),
            ..ExperimentConfig::preset(ExperimentKind::Environment, preset)
        }
    }

    /// The experiment's name: a built-in experiment's ([`ExperimentKind::name`]), or the name
    /// a registered environment is registered under.
    pub fn name(&self) -> &str {
        match (&self.experiment, &self.environment) {
            (ExperimentKind::Environment, Some(e)) => &e.name,
            (kind, _) => kind.name(),
        }
    }

    /// `true` when `D_P` adds random-policy trajectories: on the `-random` experiments, and on
    /// `mdp` and registered environments when `random_trajectories` is not 0.
    pub fn adds_random(&self) -> bool {
        self.experiment.adds_random() || (self.optional_random() && self.random_trajectories > 0)
    }

    /// `true` on the experiments whose random trajectories are optional (`mdp`, registered
    /// environments: `random_trajectories` may be 0).
    fn optional_random(&self) -> bool {
        matches!(
            self.experiment,
            ExperimentKind::Mdp | ExperimentKind::Environment
        )
    }

    /// `true` when the experiment runs on a family of MDPs, each run recording its MDP's index
    /// (its `garnet`): the Garnet experiments and registered environments.
    pub fn is_family(&self) -> bool {
        self.experiment.is_garnet() || self.experiment == ExperimentKind::Environment
    }

    /// The number of MDPs: `garnets` on the Garnet experiments and registered environments, 1
    /// on the Highway and `mdp`.
    pub fn num_mdps(&self) -> usize {
        if self.is_family() { self.garnets } else { 1 }
    }

    /// The environment family, a coordinate of the data streams' keys: 0 for the Highway, 1 for
    /// Garnets, 2 for `mdp`, and the FNV-1a hash of its name for a registered environment. Expert
    /// datasets are drawn from streams keyed by the family, not by the experiment, so `highway`
    /// and `highway-random` (and `garnet`, `garnet-random`) share their expert datasets `D_E`,
    /// as in the paper.
    pub(crate) fn family(&self) -> u64 {
        match (&self.experiment, &self.environment) {
            (ExperimentKind::Environment, Some(e)) => fnv1a(e.name.as_bytes()),
            (kind, _) => kind.family(),
        }
    }

    /// A stable code of the experiment, a coordinate of the algorithms' streams' keys: 0 to 4
    /// for the built-in experiments, the FNV-1a hash of its name for a registered environment.
    pub(crate) fn code(&self) -> u64 {
        match (&self.experiment, &self.environment) {
            (ExperimentKind::Environment, Some(e)) => fnv1a(e.name.as_bytes()),
            (kind, _) => kind.code(),
        }
    }

    /// A short hash of the configuration (hex), recorded in every run; runs of different
    /// configurations are never mixed.
    ///
    /// The `mdp` experiment's file path is recorded but not part of the id (the MDP's content
    /// hash is), so shards run from different folders still merge.
    pub fn id(&self) -> String {
        let text = match &self.mdp {
            Some(m) if m.path.is_some() => {
                let mut c = self.clone();
                c.mdp = Some(MdpSource {
                    path: None,
                    ..m.clone()
                });
                serde_json::to_string(&c)
            }
            _ => serde_json::to_string(self),
        }
        .expect("a configuration serialises");
        format!("{:016x}", fnv1a(text.as_bytes()))
    }
}

impl ParamGuard for ExperimentConfig {
    fn check(&self) -> Result<(), ParamError> {
        params::at_least_one("datasets", self.datasets)?;
        params::at_least_one("garnets", self.garnets)?;
        if !self.is_family() && self.garnets != 1 {
            return Err(ParamError::new(
                "garnets",
                self.garnets,
                format!(
                    "{} is one MDP: garnets must be 1 (it counts the MDPs of the Garnet experiments and of registered environments)",
                    self.name()
                ),
            ));
        }
        if self.horizons.is_empty() {
            return Err(ParamError::new("horizons", "[]", "give at least one H_E"));
        }
        for &h in &self.horizons {
            params::at_least_one("horizons (H_E)", h)?;
        }
        if let Some(h) = first_repeat(&self.horizons) {
            return Err(ParamError::new("horizons (H_E)", h, "is listed twice"));
        }
        if self.algorithms.is_empty() {
            return Err(ParamError::new(
                "algorithms",
                "[]",
                "give at least one algorithm",
            ));
        }
        if let Some(a) = first_repeat(&self.algorithms) {
            return Err(ParamError::new("algorithms", a, "is listed twice"));
        }
        params::at_least_one("expert_trajectories", self.expert_trajectories)?;
        // `mdp` and registered environments add random trajectories only when asked (0: none).
        if !self.optional_random() {
            params::at_least_one("random_trajectories", self.random_trajectories)?;
        }
        match (self.experiment, &self.mdp) {
            (ExperimentKind::Mdp, None) => {
                return Err(ParamError::new(
                    "mdp",
                    "null",
                    "the mdp experiment needs its MDP: start from ExperimentConfig::for_mdp",
                ));
            }
            (ExperimentKind::Mdp, Some(_)) | (_, None) => {}
            (kind, Some(m)) => {
                return Err(ParamError::new(
                    "mdp",
                    &m.hash,
                    format!("is the mdp experiment's MDP: {kind} runs on its own MDPs"),
                ));
            }
        }
        match (self.experiment, &self.environment) {
            (ExperimentKind::Environment, None) => {
                return Err(ParamError::new(
                    "environment",
                    "null",
                    "the environment experiment needs its environment's name: start from ExperimentConfig::for_environment",
                ));
            }
            (ExperimentKind::Environment, Some(e)) => {
                if e.name.parse::<ExperimentKind>().is_ok() || e.name == "environment" {
                    return Err(ParamError::new(
                        "environment",
                        &e.name,
                        "is the name of a built-in experiment: register your environment under another name",
                    ));
                }
            }
            (_, None) => {}
            (kind, Some(e)) => {
                return Err(ParamError::new(
                    "environment",
                    &e.name,
                    format!("is a registered environment: {kind} runs on its own MDPs"),
                ));
            }
        }
        params::at_least_one("random_length", self.random_length)?;
        params::discount("gamma", self.gamma)?;
        // Every dataset is allocated whole: bound it before anything runs.
        let longest = self.horizons.iter().copied().max().unwrap_or(1);
        limits::product(
            &[
                ("expert_trajectories (K_E)", self.expert_trajectories),
                ("H_E", longest),
            ],
            limits::MAX_TRANSITIONS,
            "transitions per dataset",
        )?;
        limits::product(
            &[
                ("random_trajectories", self.random_trajectories),
                ("random_length", self.random_length),
            ],
            limits::MAX_TRANSITIONS,
            "transitions per dataset",
        )?;
        if self.experiment.is_garnet() {
            GarnetParams {
                gamma: self.gamma,
                ..self.garnet.clone()
            }
            .check()?;
        }
        for (name, own) in &self.algorithm_overrides {
            if !self.algorithms.contains(name) {
                return Err(ParamError::new(
                    "algorithm_overrides",
                    name,
                    "is not among the algorithms",
                ));
            }
            for (key, value) in own {
                if self.overrides.contains_key(key) || self.sweeps.iter().any(|s| &s.key == key) {
                    return Err(ParamError::new(
                        format!("{name} {key}"),
                        value,
                        "is also set for every algorithm or swept: drop one",
                    ));
                }
            }
        }
        for (i, s) in self.sweeps.iter().enumerate() {
            if s.values.is_empty() {
                return Err(ParamError::new(
                    format!("sweep {}", s.key),
                    "[]",
                    "give at least one value",
                ));
            }
            if let Some(v) = first_repeat(&s.values) {
                return Err(ParamError::new(
                    format!("sweep {}", s.key),
                    v,
                    "is listed twice",
                ));
            }
            if self.sweeps[..i].iter().any(|o| o.key == s.key) {
                return Err(ParamError::new("sweeps", &s.key, "is swept twice"));
            }
            if self.overrides.contains_key(&s.key) {
                return Err(ParamError::new(
                    &s.key,
                    &self.overrides[&s.key],
                    "is both set and swept: drop one",
                ));
            }
        }
        Ok(())
    }
}

fn first_repeat<T: PartialEq + Clone>(items: &[T]) -> Option<T> {
    items
        .iter()
        .enumerate()
        .find(|(i, x)| items[..*i].contains(x))
        .map(|(_, x)| x.clone())
}

/// FNV-1a, 64 bits: a stable hash for identities and configuration ids.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_round_trip_and_unknown_ones_are_listed() {
        for k in ExperimentKind::ALL {
            assert_eq!(k.name().parse::<ExperimentKind>().unwrap(), k);
            assert_eq!(serde_json::to_value(k).unwrap(), json!(k.name()));
        }
        let e = "higway".parse::<ExperimentKind>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown experiment `higway` (known: highway, highway-random, garnet, garnet-random, mdp)"
        );
    }

    #[test]
    fn sweeps_parse_json_values() {
        let s: Sweep = "lambda=0,0.01,1".parse().unwrap();
        assert_eq!(s.key, "lambda");
        assert_eq!(s.values, vec![json!(0), json!(0.01), json!(1)]);
        let s: Sweep = "max_depth=1, 2,null".parse().unwrap();
        assert_eq!(s.values, vec![json!(1), json!(2), Value::Null]);
        let s: Sweep = "criterion=gini,entropy".parse().unwrap();
        assert_eq!(s.values, vec![json!("gini"), json!("entropy")]);
        assert!("lambda".parse::<Sweep>().is_err());
        assert!("lambda=".parse::<Sweep>().is_err());
        assert!("lambda=1,,2".parse::<Sweep>().is_err());
    }

    #[test]
    fn shards_are_checked_and_partition() {
        assert_eq!("2/8".parse::<Shard>().unwrap(), Shard::new(2, 8).unwrap());
        for bad in ["0/4", "5/4", "1/0", "a/4", "3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        // Every hash lands in exactly one shard.
        for h in 0..50u64 {
            let n = (1..=3)
                .filter(|&i| Shard::new(i, 3).unwrap().contains(h))
                .count();
            assert_eq!(n, 1);
        }
    }

    #[test]
    fn presets_follow_the_protocol_and_check() {
        let p = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Paper);
        assert_eq!(p.horizons, HIGHWAY_HORIZONS);
        assert_eq!((p.datasets, p.garnets, p.expert_trajectories), (100, 1, 5));
        let g = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
        assert_eq!(g.horizons, GARNET_HORIZONS);
        assert_eq!(
            (g.datasets, g.garnets, g.expert_trajectories),
            (100, 100, 1)
        );
        assert_eq!(g.num_mdps(), 100);
        for k in ExperimentKind::ALL {
            for pr in [Preset::Quick, Preset::Paper] {
                ExperimentConfig::preset(k, pr).check().unwrap();
            }
        }
    }

    #[test]
    fn bad_configurations_are_named() {
        let base = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
        let mut c = base.clone();
        c.garnets = 3;
        assert!(
            c.check()
                .unwrap_err()
                .to_string()
                .contains("garnets must be 1")
        );
        let mut c = base.clone();
        c.horizons = vec![5, 0];
        assert!(c.check().unwrap_err().to_string().contains("H_E"));
        let mut c = base.clone();
        c.horizons = vec![5, 5];
        assert!(c.check().unwrap_err().to_string().contains("listed twice"));
        let mut c = base.clone();
        c.overrides.insert("lambda".into(), json!(0.1));
        c.sweeps.push("lambda=0,1".parse().unwrap());
        assert!(
            c.check()
                .unwrap_err()
                .to_string()
                .contains("both set and swept")
        );
        let mut c = base.clone();
        c.sweeps.push("lambda=0,0".parse().unwrap());
        assert!(c.check().is_err());
        let mut c = base;
        c.gamma = 1.0;
        assert!(c.check().is_err());
    }

    #[test]
    fn the_id_changes_with_any_field() {
        let a = ExperimentConfig::preset(ExperimentKind::Highway, Preset::Quick);
        let mut b = a.clone();
        assert_eq!(a.id(), b.id());
        b.seed = 1;
        assert_ne!(a.id(), b.id());
        // FNV-1a reference values (the published test vectors).
        assert_eq!(fnv1a(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
    }
}
