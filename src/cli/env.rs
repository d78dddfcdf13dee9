//! `rcal env ...`: export the built-in environments and describe them.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use rcal::env::{Garnet, GarnetParams, Highway};
use rcal::evaluation::Evaluator;
use rcal::mdp::SparseMdp;
use rcal::solve;
use serde_json::{Value, json};

/// `rcal env` subcommands.
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Write an environment as an MDP file (format rcal-mdp/1, with state features).
    Export {
        /// The environment.
        #[command(subcommand)]
        env: ExportEnv,
    },
    /// Print an environment's sizes, its expert's and the uniform random policy's mean values,
    /// and the random policy's criterion T, as one line of JSON.
    Info {
        /// The environment.
        #[command(subcommand)]
        env: InfoEnv,
    },
}

/// The environment to export, and the file.
#[derive(Debug, Subcommand)]
pub enum ExportEnv {
    /// The Highway (729 states, 5 actions); features (v, xb, yr, xr).
    Highway {
        #[command(flatten)]
        args: HighwayArgs,
        /// The file to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// A structured Garnet drawn from a seed; features are the grid coordinates.
    Garnet {
        #[command(flatten)]
        args: GarnetArgs,
        /// The file to write.
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// The environment to describe.
#[derive(Debug, Subcommand)]
pub enum InfoEnv {
    /// The Highway.
    Highway(HighwayArgs),
    /// A structured Garnet drawn from a seed.
    Garnet(GarnetArgs),
}

/// Parameters of the Highway.
#[derive(Debug, Args)]
pub struct HighwayArgs {
    /// Discount factor, in [0, 1).
    #[arg(long, default_value_t = rcal::env::highway::DEFAULT_GAMMA, allow_negative_numbers = true)]
    gamma: f64,
}

/// Parameters of a structured Garnet; every draw left out is drawn from the seed.
#[derive(Debug, Args)]
pub struct GarnetArgs {
    /// The seed every random draw comes from.
    #[arg(long)]
    seed: u64,
    /// Discount factor, in [0, 1).
    #[arg(long, default_value_t = rcal::env::garnet::DEFAULT_GAMMA, allow_negative_numbers = true)]
    gamma: f64,
    /// Fix the number of dimensions d (2..=5).
    #[arg(long)]
    dims: Option<usize>,
    /// Fix the grid sizes, comma-separated (each 2..=10), e.g. `--sizes 4,5,6`.
    #[arg(long, value_delimiter = ',')]
    sizes: Option<Vec<usize>>,
    /// Fix the number of actions N_A (2..=10).
    #[arg(long)]
    actions: Option<usize>,
    /// Fix the branching factor N_B (2..=10, capped at the number of states).
    #[arg(long)]
    branching: Option<usize>,
    /// The spread of the successors around their centre (>= 0).
    #[arg(long, default_value_t = rcal::env::garnet::DEFAULT_SIGMA, allow_negative_numbers = true)]
    sigma: f64,
    /// Local dynamics: draw each centre around its state with this spread (>= 0) [none: uniform
    /// centres, the paper's].
    #[arg(long)]
    centre_sigma: Option<f64>,
    /// Fix the number of rewarded states (default max(1, round(N_S / 10))).
    #[arg(long)]
    rewarded_states: Option<usize>,
}

impl GarnetArgs {
    fn params(&self) -> GarnetParams {
        GarnetParams {
            dims: self.dims,
            sizes: self.sizes.clone(),
            actions: self.actions,
            branching: self.branching,
            sigma: self.sigma,
            centre_sigma: self.centre_sigma,
            rewarded_states: self.rewarded_states,
            gamma: self.gamma,
        }
    }

    fn build(&self) -> rcal::Result<Garnet> {
        Ok(Garnet::new(&self.params(), self.seed)?)
    }
}

/// Run an `rcal env` subcommand.
pub fn run(command: EnvCommand) -> rcal::Result<()> {
    match command {
        EnvCommand::Export { env } => {
            let (mdp, output) = match env {
                ExportEnv::Highway { args, output } => (Highway::new(args.gamma)?.sparse(), output),
                ExportEnv::Garnet { args, output } => (args.build()?.into_sparse(), output),
            };
            Ok(rcal::mdp::format::save(&mdp, &output)?)
        }
        EnvCommand::Info { env } => {
            let line = match env {
                InfoEnv::Highway(args) => {
                    let mdp = Highway::new(args.gamma)?.sparse();
                    let mut info = describe(&mdp)?;
                    info["env"] = json!("highway");
                    info
                }
                InfoEnv::Garnet(args) => {
                    let garnet = args.build()?;
                    let mut info = describe(garnet.sparse())?;
                    let shape = garnet.shape();
                    info["env"] = json!("garnet");
                    info["seed"] = json!(args.seed);
                    info["dims"] = json!(shape.dims());
                    info["sizes"] = json!(shape.sizes);
                    info["branching"] = json!(shape.branching);
                    info["sigma"] = json!(shape.sigma);
                    info["rewarded_states"] = json!(shape.rewarded_states);
                    info
                }
            };
            super::print_line(line)
        }
    }
}

/// Sizes, the expert's and the uniform random policy's mean values, the random policy's T.
fn describe(mdp: &SparseMdp) -> rcal::Result<Value> {
    let evaluator = Evaluator::new(mdp)?;
    let uniform = solve::uniform_weights(mdp);
    let random_value = evaluator.stochastic_mean_value(&uniform)?;
    let expert_value = evaluator.expert_value();
    // The criterion of algorithms.md (`null` where it is undefined).
    let random_t = if evaluator.criterion_defined() {
        json!((expert_value - random_value) / expert_value.abs())
    } else {
        Value::Null
    };
    Ok(json!({
        "num_states": mdp.num_states(),
        "num_actions": mdp.num_actions(),
        "num_transitions": mdp.num_transitions(),
        "gamma": mdp.gamma(),
        "expert_value": expert_value,
        "expert_iterations": evaluator.expert().iterations,
        "random_value": random_value,
        "random_T": random_t,
    }))
}
