//! Choosing the MDP of a command: a built-in environment or a user's MDP file.
//!
//! [`EnvArgs`] is flattened into every command that needs an MDP (`demos`, `fit`, `evaluate`,
//! and the experiments).

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use rcal::env::{Garnet, GarnetParams, Highway};
use rcal::mdp::SparseMdp;
use serde_json::Value;

/// The JSON number of a floating-point flag, or an error naming the flag and `NaN` or
/// `infinity` (JSON has neither: they would become `null`).
pub fn finite(flag: &str, x: f64) -> rcal::Result<Value> {
    match rcal::limits::non_finite(x) {
        Some(kind) => Err(rcal::Error::Other(format!(
            "{flag} {kind}: must be a finite number"
        ))),
        None => Ok(Value::from(x)),
    }
}

/// A built-in environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EnvName {
    /// The Highway (729 states, 5 actions).
    Highway,
    /// A structured Garnet drawn from `--env-seed`.
    Garnet,
}

/// `--env highway|garnet [--env-seed N] [--gamma G] [--garnet KEY=VALUE ...]` or `--mdp FILE`.
#[derive(Debug, Clone, Args)]
pub struct EnvArgs {
    /// A built-in environment.
    #[arg(
        long,
        value_enum,
        conflicts_with = "mdp",
        required_unless_present = "mdp"
    )]
    pub env: Option<EnvName>,
    /// The seed that draws the Garnet (the Highway has no randomness to draw).
    #[arg(long, default_value_t = 0)]
    pub env_seed: u64,
    /// A tabular MDP file (format rcal-mdp/1) instead of `--env`.
    #[arg(long, value_name = "FILE")]
    pub mdp: Option<PathBuf>,
    /// The discount factor (default: 0.99 for the built-in environments, the file's for `--mdp`).
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Garnet: fix a draw of the generator, KEY=VALUE (repeatable; the same keys as `rcal
    /// experiment --garnet`): dims, sizes (a JSON list), actions, branching, sigma,
    /// centre_sigma (local dynamics: centres drawn around each state), rewarded_states [all
    /// drawn, sigma 1, uniform centres].
    #[arg(long = "garnet", value_name = "KEY=VALUE")]
    pub garnet: Vec<String>,
    /// An old spelling (`--garnet-dims` ... `--garnet-centre-sigma`), refused with the new one.
    #[arg(long = "garnet-dims", hide = true)]
    pub old_garnet_dims: Option<String>,
    #[arg(long = "garnet-sizes", hide = true)]
    /// An old spelling, refused with the new one.
    pub old_garnet_sizes: Option<String>,
    #[arg(long = "garnet-actions", hide = true)]
    /// An old spelling, refused with the new one.
    pub old_garnet_actions: Option<String>,
    #[arg(long = "garnet-branching", hide = true)]
    /// An old spelling, refused with the new one.
    pub old_garnet_branching: Option<String>,
    #[arg(long = "garnet-centre-sigma", hide = true)]
    /// An old spelling, refused with the new one.
    pub old_garnet_centre_sigma: Option<String>,
}

/// `base` with the `--garnet KEY=VALUE` assignments applied, in order: the one parser of the
/// Garnet options for every command (`fit`, `demos`, `evaluate`, `experiment`). The keys are
/// [`GarnetParams`]' fields but `gamma` (that is `--gamma`); a value is JSON, or a bare word.
pub fn garnet_assignments(
    base: &GarnetParams,
    assignments: &[String],
) -> rcal::Result<GarnetParams> {
    let invalid =
        |m: String| -> rcal::Error { rcal::experiments::ExperimentError::Invalid(m).into() };
    // Every field, including those left out of the saved form while unset.
    let all = serde_json::to_value(GarnetParams::default().centre_sigma(1.0)).expect("serialises");
    let all = all.as_object().expect("an object");
    let mut params = base.clone();
    for g in assignments {
        let (k, v) = rcal::experiments::parse_assignment(g, "--garnet")?;
        if !all.contains_key(k) || k == "gamma" {
            let known: Vec<&str> = all
                .keys()
                .map(String::as_str)
                .filter(|k| *k != "gamma")
                .collect();
            let hint = if k.contains('-') && all.contains_key(&k.replace('-', "_")) {
                format!(
                    " (parameter keys are snake_case: `{}`)",
                    k.replace('-', "_")
                )
            } else {
                String::new()
            };
            return Err(invalid(format!(
                "--garnet `{g}`: unknown Garnet parameter `{k}`{hint} (known: {}; the discount is --gamma)",
                known.join(", ")
            )));
        }
        let mut value = serde_json::to_value(&params).expect("serialises");
        let fields = value.as_object_mut().expect("an object");
        fields.insert(k.to_string(), rcal::experiments::parse_value(v, g)?);
        params =
            serde_json::from_value(value).map_err(|e| invalid(format!("--garnet `{g}`: {e}")))?;
    }
    Ok(params)
}

impl EnvArgs {
    /// The Garnet parameters these arguments give (the rest drawn from `--env-seed`).
    pub fn garnet_params(&self) -> rcal::Result<GarnetParams> {
        let mut p = garnet_assignments(&GarnetParams::default(), &self.garnet)?;
        if let Some(g) = self.gamma {
            p.gamma = g;
        }
        Ok(p)
    }

    /// Build or load the MDP.
    pub fn load(&self) -> rcal::Result<SparseMdp> {
        for (old, key, value) in [
            ("dims", "dims", &self.old_garnet_dims),
            ("sizes", "sizes", &self.old_garnet_sizes),
            ("actions", "actions", &self.old_garnet_actions),
            ("branching", "branching", &self.old_garnet_branching),
            (
                "centre-sigma",
                "centre_sigma",
                &self.old_garnet_centre_sigma,
            ),
        ] {
            if let Some(v) = value {
                let v = if key == "sizes" {
                    format!("[{v}]")
                } else {
                    v.clone()
                };
                return Err(rcal::Error::Other(format!(
                    "--garnet-{old} is now spelt --garnet {key}={v} (the same as rcal experiment)"
                )));
            }
        }
        if !self.garnet.is_empty() && self.env != Some(EnvName::Garnet) {
            return Err(rcal::Error::Other(
                "--garnet options need --env garnet".into(),
            ));
        }
        match (&self.mdp, self.env) {
            (Some(path), _) => {
                let mdp = rcal::mdp::format::load(path)?;
                match self.gamma {
                    Some(g) => Ok(mdp.with_gamma(g)?),
                    None => Ok(mdp),
                }
            }
            (None, Some(EnvName::Highway)) => {
                Ok(Highway::new(self.gamma.unwrap_or(rcal::env::highway::DEFAULT_GAMMA))?.sparse())
            }
            (None, Some(EnvName::Garnet)) => {
                Ok(Garnet::new(&self.garnet_params()?, self.env_seed)?.into_sparse())
            }
            (None, None) => Err(rcal::Error::Other(
                "choose an MDP with --env highway|garnet or --mdp FILE".into(),
            )),
        }
    }
}
