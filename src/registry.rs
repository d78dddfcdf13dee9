//! The open registry: every component and algorithm looked up by name, built-ins and yours alike.
//!
//! A [`Registry`] maps names to apprentices (`"rcal"`, `"boosted"`, `"tree"`, `"scirl"`, `"re"`,
//! `"lspi"`), and, for the boosters, to weak learners, margins, regularisers and step schedules
//! (`steps`), and to environments of your own (MDPs to run the paper's protocols on, by name:
//! `rcal experiment NAME`, see [`Registry::environment`]). It starts with
//! the built-ins ([`Registry::builtin`]) and user code extends it:
//!
//! ```
//! # use rcal::boosting::{PointMasses, Regularizer, RegularizerContext};
//! # #[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
//! # struct SquaredReward;
//! # impl Regularizer for SquaredReward {
//! #     fn value(&self, _: &RegularizerContext<'_>) -> f64 { 0.0 }
//! #     fn subgradient(&self, _: &RegularizerContext<'_>, _: &mut PointMasses<'_>) {}
//! # }
//! use rcal::registry::Registry;
//! let mut registry = Registry::builtin();
//! registry.regularizer::<SquaredReward>("squared");
//! let overrides = serde_json::json!({"regularizer": "squared", "lambda": 0.5});
//! let rcal = registry.build("rcal", overrides.as_object().unwrap())?;
//! assert_eq!(rcal.parameters()["regularizer"], "squared");
//! # Ok::<(), rcal::Error>(())
//! ```
//!
//! Everything that makes an algorithm from a name goes through a registry: [`build`], the
//! experiments' plan and sweeps ([`Experiment::with_registry`](crate::experiments::Experiment)),
//! and, with the `cli` feature, the whole command line (`rcal::cli::main(registry)`), so a
//! researcher's own binary is the full `rcal` command with their components in it
//! (`examples/custom_learner.rs`, `examples/custom_regularizer.rs`).
//!
//! A component's options are its type's fields: the type is deserialised (with
//! `#[serde(default, deny_unknown_fields)]` on your type, unknown names are refused) from the
//! override keys that name its fields, and reported back, with their values, in the
//! apprentice's [`parameters`](Apprentice::parameters). Saved models load through typetag (each
//! weak model type registers its own tag), so they need no registry.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::algorithms::{
    BoostLearner, POWER_DECAY, Rcal, RcalParams, TreeClassifier, Typed, builtin,
};
use crate::baselines::{LspiParams, RelativeEntropyParams, ScirlParams};
use crate::boosting::{
    Margin, NoRegularizer, Regularizer, RewardSparsity, StepSize, UnitMargin, ZeroMargin,
};
use crate::environment::Environment;
use crate::error::{Error, Result};
use crate::learners::WeakLearner;
use crate::model::{Apprentice, parse_params};
use crate::params::{ParamError, ParamGuard};

/// Makes an apprentice from its parameter overrides, with the registry for its parts.
pub type ApprenticeFactory =
    Arc<dyn Fn(&Registry, &Map<String, Value>) -> Result<Box<dyn Apprentice>> + Send + Sync>;

type Options = Map<String, Value>;
type Make<T> = Arc<dyn Fn(&Options) -> Result<(Arc<T>, Options)> + Send + Sync>;

/// A component registered from its type: the option names it takes and how to make it.
struct Component<T: ?Sized> {
    keys: Vec<String>,
    make: Make<T>,
}

impl<T: ?Sized> Clone for Component<T> {
    fn clone(&self) -> Self {
        Component {
            keys: self.keys.clone(),
            make: self.make.clone(),
        }
    }
}

/// A weak learner entry: a built-in (its options are [`RcalParams`]' learner options) or a
/// user type (its own options).
#[derive(Clone)]
enum LearnerEntry {
    Builtin(fn(&RcalParams) -> Result<builtin::Made, ParamError>),
    User(Component<dyn BoostLearner>),
}

/// A step-schedule entry: the built-in `power-decay` (its options are [`RcalParams`]'
/// `step_scale` and `step_exponent`) or a user type (its own options).
#[derive(Clone)]
enum StepsEntry {
    PowerDecay,
    User(Component<dyn StepSize>),
}

/// The [`RcalParams`] fields that are the options of the built-in `power-decay` schedule.
const POWER_DECAY_OPTIONS: [&str; 2] = ["step_scale", "step_exponent"];

/// Names to apprentices, weak learners, margins, regularisers and step schedules; see the
/// [module docs](self).
#[derive(Clone)]
pub struct Registry {
    apprentices: BTreeMap<String, ApprenticeFactory>,
    /// The apprentices' names in registration order (how error messages list them).
    order: Vec<String>,
    learners: BTreeMap<String, LearnerEntry>,
    margins: BTreeMap<String, Component<dyn Margin>>,
    regularizers: BTreeMap<String, Component<dyn Regularizer>>,
    steps: BTreeMap<String, StepsEntry>,
    environments: BTreeMap<String, Component<dyn Environment + Send>>,
}

/// An environment the registry made: the MDPs, and its options with their values (every field
/// of its type, defaults included).
pub type MadeEnvironment = (Arc<dyn Environment + Send>, Map<String, Value>);

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("apprentices", &self.apprentices.keys().collect::<Vec<_>>())
            .field("learners", &self.learners.keys().collect::<Vec<_>>())
            .field("margins", &self.margins.keys().collect::<Vec<_>>())
            .field(
                "regularizers",
                &self.regularizers.keys().collect::<Vec<_>>(),
            )
            .field("steps", &self.steps.keys().collect::<Vec<_>>())
            .field(
                "environments",
                &self.environments.keys().collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Registry::builtin()
    }
}

/// The option names of a component type: the fields of its default, serialised.
fn keys_of<T: Serialize + Default>() -> Vec<String> {
    match serde_json::to_value(T::default()) {
        Ok(Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// A component of type `T` from the options it claims.
fn make_component<T: Serialize + DeserializeOwned>(
    kind: &str,
    name: &str,
    opts: &Options,
) -> Result<(T, Options)> {
    // a component without options (a unit struct) reads from `null`
    let parsed = serde_json::from_value::<T>(Value::Object(opts.clone())).or_else(|e| {
        if opts.is_empty() {
            serde_json::from_value::<T>(Value::Null).map_err(|_| e)
        } else {
            Err(e)
        }
    });
    let t = parsed.map_err(|source| Error::Json {
        context: format!("options of {kind} `{name}`"),
        source,
    })?;
    let reported = match serde_json::to_value(&t) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    Ok((t, reported))
}

impl Registry {
    /// An empty registry (no apprentice, no component).
    pub fn empty() -> Self {
        Registry {
            apprentices: BTreeMap::new(),
            order: Vec::new(),
            learners: BTreeMap::new(),
            margins: BTreeMap::new(),
            regularizers: BTreeMap::new(),
            steps: BTreeMap::new(),
            environments: BTreeMap::new(),
        }
    }

    /// The built-ins: apprentices `rcal`, `boosted`, `tree`, `scirl`, `re`, `lspi`; learners
    /// `tree`, `stump`, `regression-tree`, `linear`, `tabular`; margins `unit`, `zero`;
    /// regularisers `reward-sparsity`, `none`; step schedules `power-decay` (the default, with
    /// `step_scale` and `step_exponent`).
    pub fn builtin() -> Self {
        let mut r = Registry::empty();
        r.apprentice("rcal", |reg, o| Ok(Box::new(reg.rcal("rcal", o)?)));
        r.apprentice("boosted", |reg, o| Ok(Box::new(reg.rcal("boosted", o)?)));
        r.apprentice("tree", |_, o| {
            Ok(Box::new(TreeClassifier::from_overrides(o)?))
        });
        r.apprentice("scirl", |_, o| {
            Ok(Box::new(parse_params::<ScirlParams>("scirl", o)?))
        });
        r.apprentice("re", |_, o| {
            Ok(Box::new(parse_params::<RelativeEntropyParams>("re", o)?))
        });
        r.apprentice("lspi", |_, o| {
            Ok(Box::new(parse_params::<LspiParams>("lspi", o)?))
        });
        for (name, f) in [
            ("tree", builtin::tree as fn(&RcalParams) -> _),
            ("stump", builtin::stump),
            ("regression-tree", builtin::regression_tree),
            ("linear", builtin::linear),
            ("tabular", builtin::tabular),
        ] {
            r.learners.insert(name.into(), LearnerEntry::Builtin(f));
        }
        r.margin::<UnitMargin>("unit");
        r.margin::<ZeroMargin>("zero");
        r.regularizer::<RewardSparsity>("reward-sparsity");
        r.regularizer::<NoRegularizer>("none");
        r.steps.insert(POWER_DECAY.into(), StepsEntry::PowerDecay);
        r
    }

    /// Register (or replace) the apprentice `name`, made by `factory` from its overrides.
    pub fn apprentice(
        &mut self,
        name: &str,
        factory: impl Fn(&Registry, &Map<String, Value>) -> Result<Box<dyn Apprentice>>
        + Send
        + Sync
        + 'static,
    ) -> &mut Self {
        if self
            .apprentices
            .insert(name.into(), Arc::new(factory))
            .is_none()
        {
            self.order.push(name.into());
        }
        self
    }

    /// Register (or replace) the weak learner `name` of the boosters (`rcal`, `boosted`): type
    /// `L`, whose fields are its options (set by name like any parameter, reported in the
    /// apprentice's parameters).
    pub fn learner<L>(&mut self, name: &str) -> &mut Self
    where
        L: WeakLearner + Clone + Serialize + DeserializeOwned + Default + 'static,
    {
        let owned = name.to_string();
        let make: Make<dyn BoostLearner> = Arc::new(move |opts| {
            let (l, reported) = make_component::<L>("learner", &owned, opts)?;
            Ok((Arc::new(Typed(l)) as Arc<dyn BoostLearner>, reported))
        });
        self.learners.insert(
            name.into(),
            LearnerEntry::User(Component {
                keys: keys_of::<L>(),
                make,
            }),
        );
        self
    }

    /// Register (or replace) the margin `name` (type `M`, its fields its options).
    pub fn margin<M>(&mut self, name: &str) -> &mut Self
    where
        M: Margin + Serialize + DeserializeOwned + Default + 'static,
    {
        let owned = name.to_string();
        let make: Make<dyn Margin> = Arc::new(move |opts| {
            let (m, reported) = make_component::<M>("margin", &owned, opts)?;
            Ok((Arc::new(m) as Arc<dyn Margin>, reported))
        });
        self.margins.insert(
            name.into(),
            Component {
                keys: keys_of::<M>(),
                make,
            },
        );
        self
    }

    /// Register (or replace) the regulariser `name` (type `R`, its fields its options).
    pub fn regularizer<R>(&mut self, name: &str) -> &mut Self
    where
        R: Regularizer + Serialize + DeserializeOwned + Default + 'static,
    {
        let owned = name.to_string();
        let make: Make<dyn Regularizer> = Arc::new(move |opts| {
            let (m, reported) = make_component::<R>("regularizer", &owned, opts)?;
            Ok((Arc::new(m) as Arc<dyn Regularizer>, reported))
        });
        self.regularizers.insert(
            name.into(),
            Component {
                keys: keys_of::<R>(),
                make,
            },
        );
        self
    }

    /// Register (or replace) the step schedule `name` of the boosters, chosen with
    /// `steps = name` (type `S`, its fields its options, set and swept by name).
    pub fn steps<S>(&mut self, name: &str) -> &mut Self
    where
        S: StepSize + Serialize + DeserializeOwned + Default + 'static,
    {
        let owned = name.to_string();
        let make: Make<dyn StepSize> = Arc::new(move |opts| {
            let (s, reported) = make_component::<S>("steps", &owned, opts)?;
            Ok((Arc::new(s) as Arc<dyn StepSize>, reported))
        });
        self.steps.insert(
            name.into(),
            StepsEntry::User(Component {
                keys: keys_of::<S>(),
                make,
            }),
        );
        self
    }

    /// Register (or replace) the environment `name`: type `E`, whose fields are its options
    /// (`rcal experiment NAME --env KEY=VALUE`, or
    /// [`ExperimentConfig::for_environment`](crate::experiments::ExperimentConfig::for_environment)),
    /// and whose MDPs ([`Environment::mdp`]) the paper's protocol runs on, as it does on the
    /// Highway and the Garnets: an expert by policy iteration, `K_E` expert trajectories of each
    /// `H_E`, optionally uniform-random trajectories, every algorithm, sweeps, shards, `rcal
    /// tune`.
    ///
    /// The built-in experiments' names (`highway`, `highway-random`, `garnet`, `garnet-random`,
    /// `mdp`) are taken: an environment registered under one is refused when an experiment is
    /// configured on it. Use kebab-case, like the built-ins.
    pub fn environment<E>(&mut self, name: &str) -> &mut Self
    where
        E: Environment + Send + Serialize + DeserializeOwned + Default + 'static,
    {
        let owned = name.to_string();
        let make: Make<dyn Environment + Send> = Arc::new(move |opts| {
            let (e, reported) = make_component::<E>("environment", &owned, opts)?;
            Ok((Arc::new(e) as Arc<dyn Environment + Send>, reported))
        });
        self.environments.insert(
            name.into(),
            Component {
                keys: keys_of::<E>(),
                make,
            },
        );
        self
    }

    /// The registered environments' names, sorted (the built-in experiments are not among them:
    /// see [`ExperimentKind`](crate::experiments::ExperimentKind)).
    pub fn environments(&self) -> Vec<&str> {
        self.environments.keys().map(String::as_str).collect()
    }

    /// `true` when an environment is registered under `name`.
    pub fn has_environment(&self, name: &str) -> bool {
        self.environments.contains_key(name)
    }

    /// The environment `name` with `options` (its type's fields by name; the others keep their
    /// defaults): the environment and every option with its value. An unknown name, an unknown
    /// option or a bad value is an error naming it.
    pub fn make_environment(
        &self,
        name: &str,
        options: &Map<String, Value>,
    ) -> Result<MadeEnvironment> {
        match self.environments.get(name) {
            Some(c) => (c.make)(options),
            None => Err(Error::Other(format!(
                "unknown environment `{name}` (registered: {})",
                if self.environments.is_empty() {
                    "none".to_string()
                } else {
                    self.environments().join(", ")
                }
            ))),
        }
    }

    /// The apprentices' names, in registration order (the built-ins first).
    pub fn apprentices(&self) -> Vec<&str> {
        self.order.iter().map(String::as_str).collect()
    }

    /// The weak learners' names, sorted.
    pub fn learners(&self) -> Vec<&str> {
        self.learners.keys().map(String::as_str).collect()
    }

    /// The margins' names, sorted.
    pub fn margins(&self) -> Vec<&str> {
        self.margins.keys().map(String::as_str).collect()
    }

    /// The regularisers' names, sorted.
    pub fn regularizers(&self) -> Vec<&str> {
        self.regularizers.keys().map(String::as_str).collect()
    }

    /// The step schedules' names, sorted.
    pub fn schedules(&self) -> Vec<&str> {
        self.steps.keys().map(String::as_str).collect()
    }

    /// Make the apprentice `name` with its default parameters, overridden by `overrides` (a
    /// flat JSON object of parameter names to values; an unknown name or a bad value is an
    /// error naming it).
    pub fn build(&self, name: &str, overrides: &Map<String, Value>) -> Result<Box<dyn Apprentice>> {
        match self.apprentices.get(name) {
            Some(f) => f(self, overrides),
            None => Err(Error::Other(format!(
                "unknown algorithm `{name}` (known: {})",
                self.apprentices().join(", ")
            ))),
        }
    }

    /// `"; `key` is an option of learner `x`: choose it with `learner=x` (--set learner=x)"`
    /// when registered parts have `key` as an option, else `""`.
    fn owner_hint(&self, key: &str) -> String {
        let mut owners = Vec::new();
        for (name, entry) in &self.learners {
            if let LearnerEntry::User(c) = entry
                && c.keys.iter().any(|k| k == key)
            {
                owners.push(("learner", name));
            }
        }
        let keyed = |c_keys: &[String]| c_keys.iter().any(|k| k == key);
        owners.extend(
            (self.margins.iter())
                .filter(|(_, c)| keyed(&c.keys))
                .map(|(n, _)| ("margin", n)),
        );
        owners.extend(
            (self.regularizers.iter())
                .filter(|(_, c)| keyed(&c.keys))
                .map(|(n, _)| ("regularizer", n)),
        );
        for (name, entry) in &self.steps {
            if let StepsEntry::User(c) = entry
                && keyed(&c.keys)
            {
                owners.push(("steps", name));
            }
        }
        if owners.is_empty() {
            return String::new();
        }
        let list: Vec<String> = owners.iter().map(|(k, n)| format!("{k} `{n}`")).collect();
        let (kind, name) = owners[0];
        format!(
            "; `{key}` {} {}: choose it with `{kind}={name}` (--set {kind}={name})",
            OPTION_OF,
            list.join(", ")
        )
    }

    /// The booster `name` (`"rcal"`, or `"boosted"`, which refuses a non-zero `lambda`) from
    /// `overrides` of [`RcalParams`] and of its parts' options.
    pub fn rcal(&self, name: &str, overrides: &Map<String, Value>) -> Result<Rcal> {
        // `steps` is not serialised at its default, so it is added by hand
        let mut own = keys_of::<RcalParams>();
        own.push("steps".into());
        let (mine, rest): (Map<_, _>, Map<_, _>) = overrides
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .partition(|(k, _)| own.contains(k));
        let mut params: RcalParams = parse_params(name, &mine)?;
        if name == "boosted" {
            if mine.contains_key("lambda") && params.lambda != 0.0 {
                return Err(ParamError::new(
                    "lambda",
                    crate::limits::number(params.lambda),
                    "boosted classification is RCAL with lambda = 0 (use the `rcal` algorithm to set lambda)",
                )
                .into());
            }
            params.lambda = 0.0;
        }
        let unknown = |kind: &str, value: &str, known: Vec<&str>| -> Error {
            ParamError::new(
                kind,
                format!("\"{value}\""),
                format!("unknown {kind} (known: {})", known.join(", ")),
            )
            .into()
        };
        let margin = self
            .margins
            .get(&params.margin)
            .ok_or_else(|| unknown("margin", &params.margin, self.margins()))?;
        let regularizer = self
            .regularizers
            .get(&params.regularizer)
            .ok_or_else(|| unknown("regularizer", &params.regularizer, self.regularizers()))?;
        let learner = self
            .learners
            .get(&params.learner)
            .ok_or_else(|| unknown("learner", &params.learner, self.learners()))?;
        let steps = self
            .steps
            .get(&params.steps)
            .ok_or_else(|| unknown("steps", &params.steps, self.schedules()))?;
        // route the other keys to the part that has them
        let learner_keys: &[String] = match learner {
            LearnerEntry::Builtin(_) => &[],
            LearnerEntry::User(c) => &c.keys,
        };
        let steps_keys: &[String] = match steps {
            StepsEntry::PowerDecay => &[],
            StepsEntry::User(c) => &c.keys,
        };
        let (mut lo, mut mo, mut ro, mut so) = (Map::new(), Map::new(), Map::new(), Map::new());
        for (k, v) in rest {
            let mut claimed = false;
            for (keys, opts) in [
                (learner_keys, &mut lo),
                (&margin.keys[..], &mut mo),
                (&regularizer.keys[..], &mut ro),
                (steps_keys, &mut so),
            ] {
                if keys.contains(&k) {
                    opts.insert(k.clone(), v.clone());
                    claimed = true;
                }
            }
            if !claimed {
                return Err(Error::Other(format!(
                    "algorithm `{name}`: parameter `{k}`: unknown field `{k}` (not a parameter of \
                     `{name}`, of learner `{}`, margin `{}`, regularizer `{}` or steps `{}`){}",
                    params.learner,
                    params.margin,
                    params.regularizer,
                    params.steps,
                    self.owner_hint(&k)
                )));
            }
        }
        params.check()?;
        let (learner, resolved, learner_options) = match learner {
            LearnerEntry::Builtin(f) => {
                let (l, resolved) = f(&params)?;
                (l, resolved, Map::new())
            }
            LearnerEntry::User(c) => {
                crate::algorithms::no_builtin_options(&params)?;
                let (l, reported) = (c.make)(&lo)?;
                let mut resolved = params.clone();
                resolved.merge_points =
                    crate::algorithms::merge_points(&params, l.is_classifier())?;
                (l, resolved, reported)
            }
        };
        let (margin, margin_options) = (margin.make)(&mo)?;
        let (regularizer, regularizer_options) = (regularizer.make)(&ro)?;
        let mut reported = match serde_json::to_value(&resolved) {
            Ok(Value::Object(m)) => m,
            _ => Map::new(),
        };
        let (steps, steps_options): (Arc<dyn StepSize>, _) = match steps {
            StepsEntry::PowerDecay => {
                // reported (so that the plan knows `steps` as a parameter), though not saved
                // in models (see `RcalParams::steps`)
                reported.insert("steps".into(), POWER_DECAY.into());
                (Arc::new(resolved.power_decay()), Map::new())
            }
            StepsEntry::User(c) => {
                // `step_scale` and `step_exponent` are `power-decay`'s: refused when set, and
                // not reported, for another schedule
                for key in POWER_DECAY_OPTIONS {
                    if let Some(v) = mine.get(key) {
                        return Err(ParamError::new(
                            key,
                            v,
                            format!("does not apply to steps `{}`", params.steps),
                        )
                        .into());
                    }
                    reported.remove(key);
                }
                (c.make)(&so)?
            }
        };
        for opts in [
            learner_options,
            margin_options,
            regularizer_options,
            steps_options,
        ] {
            reported.extend(opts);
        }
        Ok(Rcal::from_parts(
            name,
            resolved,
            learner,
            margin,
            regularizer,
            steps,
            Value::Object(reported),
        ))
    }
}

/// How an error says that a key is an option of a registered part not chosen (the experiments'
/// plan passes such an error on: the key applies once the part is chosen).
pub const OPTION_OF: &str = "is an option of";

/// The names [`build`] knows (the built-in apprentices).
pub const ALGORITHMS: &[&str] = &["rcal", "boosted", "tree", "scirl", "re", "lspi"];

/// [`Registry::build`] on the built-ins ([`Registry::builtin`]).
pub fn build(name: &str, overrides: &Map<String, Value>) -> Result<Box<dyn Apprentice>> {
    Registry::builtin().build(name, overrides)
}

#[cfg(test)]
mod baseline_tests;
#[cfg(test)]
mod rcal_tests;
#[cfg(test)]
mod tree_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_builtin_names_are_the_documented_ones() {
        let r = Registry::builtin();
        assert_eq!(r.apprentices(), ALGORITHMS);
        assert_eq!(
            r.learners(),
            ["linear", "regression-tree", "stump", "tabular", "tree"]
        );
        assert_eq!(r.margins(), ["unit", "zero"]);
        assert_eq!(r.regularizers(), ["none", "reward-sparsity"]);
        assert_eq!(r.schedules(), ["power-decay"]);
    }

    #[test]
    fn unknown_parts_are_refused_with_the_known_names() {
        let e = build("rcal", json!({"learner": "forest"}).as_object().unwrap())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid parameter `learner` = \"forest\": unknown learner (known: linear, \
             regression-tree, stump, tabular, tree)"
        );
        let e = build("rcal", json!({"regularizer": "l2"}).as_object().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown regularizer (known: none, reward-sparsity)"),
            "{e}"
        );
        let e = build("rcal", json!({"steps": "cosine"}).as_object().unwrap())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid parameter `steps` = \"cosine\": unknown steps (known: power-decay)"
        );
    }
}
