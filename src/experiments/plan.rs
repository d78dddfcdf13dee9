//! The list of runs of a configuration: the algorithms with their overrides and swept values,
//! crossed with the MDPs, the `H_E` grid and the datasets.

use std::collections::{HashMap, HashSet};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::ExperimentError;
use super::config::{ExperimentConfig, Shard, fnv1a};
use crate::error::{Error, Result};
use crate::limits;
use crate::model::Apprentice;

/// The function that makes an algorithm from its name and parameter overrides, as
/// [`build`](crate::registry::build) does.
pub type Builder<'a> = dyn Fn(&str, &Map<String, Value>) -> Result<Box<dyn Apprentice>> + Sync + 'a;

/// Which selected algorithms a parameter key (override or sweep) applies to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Applicability {
    /// The key.
    pub key: String,
    /// `true` for a swept key, `false` for an override.
    pub swept: bool,
    /// The algorithms it applies to, in the configuration's order.
    pub algorithms: Vec<String>,
    /// The algorithms that have the parameter but fix it by definition (they refuse every other
    /// value: boosted classification's `lambda = 0`); they run once, with their value.
    #[serde(default)]
    pub fixed: Vec<String>,
}

/// One series: an algorithm with one combination of swept values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// The algorithm.
    pub algorithm: String,
    /// Its swept values (empty when no sweep applies to it).
    pub sweep: Map<String, Value>,
}

impl Series {
    /// `rcal`, or `rcal lambda=0.1 rounds=10`.
    pub fn label(&self) -> String {
        let mut s = self.algorithm.clone();
        for (k, v) in &self.sweep {
            s.push_str(&format!(" {k}={v}"));
        }
        s
    }
}

pub(crate) struct Variant {
    pub series: Series,
    pub apprentice: Box<dyn Apprentice>,
    pub parameters: Value,
    /// `(fnv(algorithm), fnv(sweep as JSON))`, the last coordinates of the fit stream; the
    /// sweep without the prefix key when the variant has a [`prefix`](Self::prefix), so that
    /// the variants of one family draw the same stream.
    pub codes: (u64, u64),
    /// When the apprentice scores its [`prefix_key`](Apprentice::prefix_key) as prefixes of
    /// one fit and the key is swept: the key and this variant's length. The variants with the
    /// same `codes` and a prefix (same algorithm, same other swept values) are one family,
    /// fitted once per dataset.
    pub prefix: Option<(String, usize)>,
}

/// The coordinates of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunKey {
    /// The Garnet (`None` on the Highway).
    pub garnet: Option<usize>,
    /// The expert trajectory length.
    pub h_e: usize,
    /// The dataset, from 0.
    pub dataset: usize,
    /// The algorithm.
    pub algorithm: String,
    /// The swept values.
    pub sweep: Map<String, Value>,
}

impl RunKey {
    /// The identity of the run: what makes it unique in a configuration.
    pub(crate) fn identity(&self) -> String {
        identity(
            self.garnet,
            self.h_e,
            self.dataset,
            &self.algorithm,
            &self.sweep,
        )
    }

    /// The shard of `count` that does this run (`--shard I/count`), as the runner assigns runs:
    /// by a hash of the run's identity.
    pub fn shard(&self, count: usize) -> std::result::Result<Shard, ExperimentError> {
        if count == 0 {
            return Shard::new(1, 0);
        }
        let hash = fnv1a(self.identity().as_bytes());
        Shard::new((hash % count as u64) as usize + 1, count)
    }
}

impl std::fmt::Display for RunKey {
    /// `rcal lambda=0.1, garnet 2, H_E 50, dataset 3`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let series = Series {
            algorithm: self.algorithm.clone(),
            sweep: self.sweep.clone(),
        };
        write!(f, "{}", series.label())?;
        if let Some(g) = self.garnet {
            write!(f, ", garnet {g}")?;
        }
        write!(f, ", H_E {}, dataset {}", self.h_e, self.dataset)
    }
}

/// A run in the plan, by indices.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunSpec {
    pub mdp: usize,
    pub h_e: usize,
    pub dataset: usize,
    pub variant: usize,
}

/// The identity of a run: what makes it unique in a configuration.
pub(crate) fn identity(
    garnet: Option<usize>,
    h_e: usize,
    dataset: usize,
    algorithm: &str,
    sweep: &Map<String, Value>,
) -> String {
    let g = garnet.map_or_else(|| "-".to_string(), |g| g.to_string());
    let sweep = serde_json::to_string(sweep).expect("JSON values serialise");
    format!("{g}/{h_e}/{dataset}/{algorithm}/{sweep}")
}

/// Which algorithms `key` (set to each of `values`) applies to; see the module docs for the rule.
/// The parameter and value the Garnet protocols give every algorithm that has it.
pub const GARNET_FEATURES: (&str, &str) = ("features", "gaussian");

fn applicability(
    key: &str,
    swept: bool,
    values: &[Value],
    defaults: &[(String, Map<String, Value>)],
    bases: &[Map<String, Value>],
    build: &Builder<'_>,
) -> Result<Applicability> {
    let mut algorithms = Vec::new();
    let mut fixed = Vec::new();
    let mut refusal = None;
    for ((name, params), base) in defaults.iter().zip(bases) {
        let Some(default) = params.get(key) else {
            continue;
        };
        let mut failures = Vec::new();
        for v in values {
            let mut one = base.clone();
            one.insert(key.to_string(), v.clone());
            if let Err(e) = build(name, &one) {
                failures.push((v, e));
            }
        }
        let non_default = values.iter().filter(|v| !same_value(v, default)).count();
        if failures.is_empty() {
            algorithms.push(name.clone());
        } else if failures.len() == non_default
            && failures.iter().all(|(v, _)| !same_value(v, default))
        {
            // Every change is refused: the parameter is fixed by the algorithm's definition
            // (boosted classification's lambda = 0).
            fixed.push(name.clone());
            refusal.get_or_insert_with(|| (name.clone(), failures.swap_remove(0)));
        } else {
            let (v, e) = failures.swap_remove(0);
            return Err(Error::Other(format!(
                "algorithm `{name}` refuses {key} = {v}: {e}"
            )));
        }
    }
    if let (true, None, Some(first)) = (algorithms.is_empty(), &refusal, values.first()) {
        // A key no selected algorithm has as configured may be an option of a registered part
        // not chosen (a user learner's): the builder's error says which part to choose.
        for ((name, _), base) in defaults.iter().zip(bases) {
            let mut one = base.clone();
            one.insert(key.to_string(), first.clone());
            let message = build(name, &one).err().map(|e| e.to_string());
            if let Some(i) = message
                .as_deref()
                .and_then(|m| m.find(crate::registry::OPTION_OF))
            {
                let hint = &message.as_deref().unwrap_or_default()[i..];
                return Err(Error::Other(format!(
                    "`{key}` is not a parameter of the selected algorithms as configured; it {hint}"
                )));
            }
        }
    }
    if algorithms.is_empty() {
        return Err(match refusal {
            Some((name, (v, e))) => Error::Other(format!(
                "`{key}` cannot be changed on the selected algorithms ({name} refuses {key} = {v}: {e})"
            )),
            None => ExperimentError::UnknownParameter {
                key: key.to_string(),
                parameters: defaults
                    .iter()
                    .map(|(a, p)| (a.clone(), p.keys().cloned().collect()))
                    .collect(),
            }
            .into(),
        });
    }
    Ok(Applicability {
        key: key.to_string(),
        swept,
        algorithms,
        fixed,
    })
}

/// JSON equality with numbers compared by value (`0` equals `0.0`).
fn same_value(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// The algorithms of a configuration, built and checked, with what its keys apply to.
pub struct Plan {
    pub(crate) variants: Vec<Variant>,
    /// What each override and sweep key applies to.
    pub applies: Vec<Applicability>,
    garnet: bool,
    mdps: usize,
    horizons: Vec<usize>,
    datasets: usize,
}

impl std::fmt::Debug for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plan")
            .field("series", &self.series())
            .field("applies", &self.applies)
            .field("total_runs", &self.total_runs())
            .finish()
    }
}

impl Plan {
    /// Build every algorithm of `config` with its overrides and swept values.
    ///
    /// Errors: an unknown algorithm (from `build`), a key that applies to no selected algorithm,
    /// a value an algorithm refuses (named with the algorithm and the values).
    pub fn new(config: &ExperimentConfig, build: &Builder<'_>) -> Result<Self> {
        // The grid of the sweeps, bounded before it is built.
        let grid: Vec<(&str, usize)> = config
            .sweeps
            .iter()
            .map(|s| (s.key.as_str(), s.values.len()))
            .collect();
        limits::product(&grid, limits::MAX_RUNS, "series")?;
        let empty = Map::new();
        let mut keys_of = Vec::with_capacity(config.algorithms.len());
        let mut bases = Vec::with_capacity(config.algorithms.len());
        for name in &config.algorithms {
            let object = |a: Box<dyn Apprentice>| match a.parameters() {
                Value::Object(m) => m,
                _ => Map::new(),
            };
            let plain = object(build(name, &empty)?);
            // The overrides that choose a part by name (`learner`, `regularizer`, ... : a
            // string value of one of the algorithm's parameters) bring the part's options with
            // them: the algorithm's parameters are those it has with these overrides.
            let base: Map<String, Value> = config
                .overrides
                .iter()
                .filter(|(k, v)| plain.contains_key(*k) && v.is_string())
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            let defaults = match build(name, &base) {
                Ok(a) if !base.is_empty() => object(a),
                _ => plain,
            };
            keys_of.push((name.clone(), defaults));
            bases.push(base);
        }
        let mut applies = Vec::new();
        let keys = config
            .overrides
            .iter()
            .map(|(k, v)| (k, false, std::slice::from_ref(v)))
            .chain(config.sweeps.iter().map(|s| (&s.key, true, &s.values[..])));
        for (key, swept, values) in keys {
            let a = applicability(key, swept, values, &keys_of, &bases, build)?;
            applies.push(a);
        }
        let applies_to = |name: &str, key: &str| {
            applies
                .iter()
                .any(|a| a.key == key && a.algorithms.iter().any(|x| x == name))
        };
        let mut variants = Vec::new();
        for (name, defaults) in &keys_of {
            let has = |k: &str| applies_to(name, k);
            let mut base: Map<String, Value> = config
                .overrides
                .iter()
                .filter(|(k, _)| has(k))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            // This algorithm's own settings (what `rcal tune` chose).
            if let Some(own) = config.algorithm_overrides.get(name) {
                base.extend(own.iter().map(|(k, v)| (k.clone(), v.clone())));
            }
            // The protocol's feature choice (algorithms.md): one-hot on the Highway (what
            // `auto` picks for its 3,645 pairs), Gaussian ALD features on every Garnet, small
            // or large, unless the caller sets or sweeps `features` itself.
            if config.experiment.is_garnet()
                && defaults.contains_key(GARNET_FEATURES.0)
                && !base.contains_key(GARNET_FEATURES.0)
            {
                base.insert(GARNET_FEATURES.0.into(), Value::from(GARNET_FEATURES.1));
            }
            // The grid over the sweeps that apply, the first sweep varying slowest.
            let mut combos = vec![Map::new()];
            for s in config.sweeps.iter().filter(|s| has(&s.key)) {
                combos = combos
                    .into_iter()
                    .flat_map(|c| {
                        s.values.iter().map(move |v| {
                            let mut c = c.clone();
                            c.insert(s.key.clone(), v.clone());
                            c
                        })
                    })
                    .collect();
            }
            for sweep in combos {
                let mut overrides = base.clone();
                overrides.extend(sweep.iter().map(|(k, v)| (k.clone(), v.clone())));
                let apprentice = build(name, &overrides).map_err(|e| {
                    Error::Other(format!(
                        "algorithm `{name}` with {}: {e}",
                        Value::Object(overrides.clone())
                    ))
                })?;
                let parameters = apprentice.parameters();
                let prefix = apprentice
                    .prefix_key()
                    .filter(|k| sweep.contains_key(*k))
                    .and_then(|k| {
                        let length = parameters.get(k)?.as_u64()?;
                        Some((k.to_string(), usize::try_from(length).ok()?))
                    });
                // The fit stream of a prefix family is keyed without the prefix length.
                let mut keyed = sweep.clone();
                if let Some((k, _)) = &prefix {
                    keyed.remove(k);
                }
                let sweep_json = serde_json::to_string(&keyed).expect("JSON serialises");
                variants.push(Variant {
                    codes: (fnv1a(name.as_bytes()), fnv1a(sweep_json.as_bytes())),
                    prefix,
                    series: Series {
                        algorithm: name.clone(),
                        sweep,
                    },
                    apprentice,
                    parameters,
                });
            }
        }
        limits::product(
            &[
                ("MDPs", config.num_mdps()),
                ("H_E values", config.horizons.len()),
                ("datasets", config.datasets),
                ("series", variants.len()),
            ],
            limits::MAX_RUNS,
            "runs",
        )?;
        Ok(Plan {
            variants,
            applies,
            garnet: config.is_family(),
            mdps: config.num_mdps(),
            horizons: config.horizons.clone(),
            datasets: config.datasets,
        })
    }

    /// The series (algorithm and swept values), in the order of the table's columns.
    pub fn series(&self) -> Vec<Series> {
        self.variants.iter().map(|v| v.series.clone()).collect()
    }

    /// Each series with the parameters its algorithm reports (every option, resolved: what
    /// `--dry-run` prints).
    pub fn parameters(&self) -> Vec<(Series, Value)> {
        self.variants
            .iter()
            .map(|v| (v.series.clone(), v.parameters.clone()))
            .collect()
    }

    /// The number of runs of the whole configuration (every shard).
    pub fn total_runs(&self) -> usize {
        self.mdps * self.horizons.len() * self.datasets * self.variants.len()
    }

    /// The number of fits of the whole configuration run at once (one shard, from an empty
    /// folder): [`total_runs`](Self::total_runs) less the runs scored as prefixes of another
    /// run's fit ([`prefix_sweeps`](Self::prefix_sweeps)).
    pub fn total_fits(&self) -> usize {
        let mut families = HashSet::new();
        let fits = (0..self.variants.len())
            .filter(|&i| match self.variants[i].prefix {
                Some(_) => families.insert(self.variants[i].codes),
                None => true,
            })
            .count();
        self.mdps * self.horizons.len() * self.datasets * fits
    }

    /// The swept keys scored as prefixes of one fit ([`Apprentice::prefix_key`]: `rounds` on
    /// the boosters), each with the algorithms that do so, in the configuration's order.
    pub fn prefix_sweeps(&self) -> Vec<(String, Vec<String>)> {
        let mut out: Vec<(String, Vec<String>)> = Vec::new();
        for v in &self.variants {
            let Some((key, _)) = &v.prefix else { continue };
            let algorithm = &v.series.algorithm;
            match out.iter_mut().find(|(k, _)| k == key) {
                Some((_, algorithms)) if algorithms.contains(algorithm) => {}
                Some((_, algorithms)) => algorithms.push(algorithm.clone()),
                None => out.push((key.clone(), vec![algorithm.clone()])),
            }
        }
        out
    }

    /// `runs` (of one MDP) as fits: the runs at the same `H_E` and dataset whose variants are
    /// one prefix family are one fit; every other run is a fit of its own. In the order of
    /// each fit's first run.
    pub(crate) fn fits(&self, runs: &[RunSpec]) -> Vec<Vec<RunSpec>> {
        let mut fits: Vec<Vec<RunSpec>> = Vec::new();
        let mut family: HashMap<(usize, usize, usize, (u64, u64)), usize> = HashMap::new();
        for &run in runs {
            let v = &self.variants[run.variant];
            if v.prefix.is_some() {
                let key = (run.mdp, run.h_e, run.dataset, v.codes);
                if let Some(&i) = family.get(&key) {
                    fits[i].push(run);
                    continue;
                }
                family.insert(key, fits.len());
            }
            fits.push(vec![run]);
        }
        fits
    }

    /// `fits` (of [`fits`](Self::fits)) grouped by dataset (`H_E` and dataset), in the order of
    /// each group's first fit: the fits of a group share a [`Memo`](crate::mdp::Memo).
    pub(crate) fn dataset_groups(fits: Vec<Vec<RunSpec>>) -> Vec<Vec<Vec<RunSpec>>> {
        let mut groups: Vec<Vec<Vec<RunSpec>>> = Vec::new();
        let mut index: HashMap<(usize, usize, usize), usize> = HashMap::new();
        for fit in fits {
            let first = fit[0];
            let key = (first.mdp, first.h_e, first.dataset);
            match index.get(&key) {
                Some(&i) => groups[i].push(fit),
                None => {
                    index.insert(key, groups.len());
                    groups.push(vec![fit]);
                }
            }
        }
        groups
    }

    /// Every run, MDP-major then `H_E`, dataset, series.
    pub(crate) fn runs(&self) -> impl Iterator<Item = RunSpec> + '_ {
        (0..self.mdps).flat_map(move |mdp| {
            self.horizons.iter().flat_map(move |&h_e| {
                (0..self.datasets).flat_map(move |dataset| {
                    (0..self.variants.len()).map(move |variant| RunSpec {
                        mdp,
                        h_e,
                        dataset,
                        variant,
                    })
                })
            })
        })
    }

    pub(crate) fn garnet_of(&self, mdp: usize) -> Option<usize> {
        self.garnet.then_some(mdp)
    }

    /// The key of `run`.
    pub(crate) fn key(&self, run: &RunSpec) -> RunKey {
        let s = &self.variants[run.variant].series;
        RunKey {
            garnet: self.garnet_of(run.mdp),
            h_e: run.h_e,
            dataset: run.dataset,
            algorithm: s.algorithm.clone(),
            sweep: s.sweep.clone(),
        }
    }

    /// The identity of `run`.
    pub(crate) fn identity(&self, run: &RunSpec) -> String {
        let s = &self.variants[run.variant].series;
        identity(
            self.garnet_of(run.mdp),
            run.h_e,
            run.dataset,
            &s.algorithm,
            &s.sweep,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{ExperimentKind, Preset};

    fn features_of(kind: ExperimentKind, overrides: &[(&str, Value)]) -> Vec<(String, Value)> {
        let mut config = ExperimentConfig::preset(kind, Preset::Quick);
        config.algorithms = vec!["rcal".into(), "scirl".into(), "lspi".into()];
        config.overrides = overrides
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        let plan = Plan::new(&config, &crate::registry::build).unwrap();
        plan.variants
            .iter()
            .map(|v| (v.series.algorithm.clone(), v.parameters["features"].clone()))
            .collect()
    }

    #[test]
    fn garnets_get_gaussian_features_unless_the_caller_says_otherwise() {
        let gaussian = Value::from("gaussian");
        // rcal has no `features`: Null; the IRL and LSPI baselines get the protocol's choice.
        assert_eq!(
            features_of(ExperimentKind::Garnet, &[]),
            vec![
                ("rcal".into(), Value::Null),
                ("scirl".into(), gaussian.clone()),
                ("lspi".into(), gaussian.clone()),
            ]
        );
        // The Highway keeps the default (`auto`: one-hot for its 3,645 pairs).
        let highway = features_of(ExperimentKind::HighwayRandom, &[]);
        assert_eq!(highway[1].1, Value::from("auto"));
        // An explicit choice wins.
        let onehot = features_of(
            ExperimentKind::GarnetRandom,
            &[("features", "onehot".into())],
        );
        assert_eq!(onehot[1].1, Value::from("onehot"));
    }
}
