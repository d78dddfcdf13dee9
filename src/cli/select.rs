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

/// `--env highway|garnet [--env-seed N] [--gamma G] [--garnet-...]` or `--mdp FILE`.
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
    /// Garnet: fix the number of dimensions d (2..=5) instead of drawing it.
    #[arg(long)]
    pub garnet_dims: Option<usize>,
    /// Garnet: fix the grid sizes, comma-separated (each 2..=10).
    #[arg(long, value_delimiter = ',')]
    pub garnet_sizes: Option<Vec<usize>>,
    /// Garnet: fix the number of actions (2..=10).
    #[arg(long)]
    pub garnet_actions: Option<usize>,
    /// Garnet: fix the branching factor (2..=10).
    #[arg(long)]
    pub garnet_branching: Option<usize>,
    /// Garnet: local dynamics, centres drawn around each state with this spread (>= 0)
    /// [none: uniform centres, the paper's].
    #[arg(long)]
    pub garnet_centre_sigma: Option<f64>,
}

impl EnvArgs {
    /// The Garnet parameters these arguments give (the rest drawn from `--env-seed`).
    pub fn garnet_params(&self) -> GarnetParams {
        let mut p = GarnetParams {
            dims: self.garnet_dims,
            sizes: self.garnet_sizes.clone(),
            actions: self.garnet_actions,
            branching: self.garnet_branching,
            centre_sigma: self.garnet_centre_sigma,
            ..GarnetParams::default()
        };
        if let Some(g) = self.gamma {
            p.gamma = g;
        }
        p
    }

    /// Build or load the MDP.
    pub fn load(&self) -> rcal::Result<SparseMdp> {
        let garnet_only = self.garnet_dims.is_some()
            || self.garnet_sizes.is_some()
            || self.garnet_actions.is_some()
            || self.garnet_branching.is_some()
            || self.garnet_centre_sigma.is_some();
        if garnet_only && self.env != Some(EnvName::Garnet) {
            return Err(rcal::Error::Other(
                "--garnet-* options need --env garnet".into(),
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
                Ok(Garnet::new(&self.garnet_params(), self.env_seed)?.into_sparse())
            }
            (None, None) => Err(rcal::Error::Other(
                "choose an MDP with --env highway|garnet or --mdp FILE".into(),
            )),
        }
    }
}
