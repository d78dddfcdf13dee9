//! `rcal demos`: sample demonstrations into a JSONL file.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use rcal::data::{sample_trajectories_with, write_transition};
use rcal::policy::UniformPolicy;

use super::select::EnvArgs;

/// Whose behaviour to sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicyName {
    /// The optimal policy (policy iteration, ties to the lowest action).
    Expert,
    /// The uniform random policy.
    Random,
}

/// `rcal demos` arguments.
#[derive(Debug, Clone, Args)]
pub struct DemosArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// The policy to follow.
    #[arg(long, value_enum, default_value = "expert")]
    policy: PolicyName,
    /// The number of trajectories, each from a uniformly drawn start state.
    #[arg(long, default_value_t = 5)]
    trajectories: usize,
    /// The length of each trajectory.
    #[arg(long, default_value_t = 50)]
    length: usize,
    /// The seed of the sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The output file (JSON Lines, one transition per line).
    #[arg(short, long, value_name = "FILE.jsonl")]
    output: PathBuf,
}

/// Run `rcal demos`.
pub fn run(args: DemosArgs) -> rcal::Result<()> {
    rcal::params::at_least_one("trajectories", args.trajectories)?;
    rcal::params::at_least_one("length", args.length)?;
    let total = rcal::limits::product(
        &[
            ("--trajectories", args.trajectories),
            ("--length", args.length),
        ],
        rcal::limits::MAX_TRANSITIONS,
        "transitions",
    )?;
    rcal::outfile::check_target(&args.output)?;
    if let Some(mdp) = &args.env.mdp {
        rcal::outfile::check_not_input(&args.output, &[mdp])?;
    }
    let mdp = args.env.load()?;
    let mut rng = rcal::rng::seeded(args.seed);
    // Streamed into the temporary file as they are drawn; renamed over the target at the end.
    let mut file = rcal::outfile::AtomicFile::create(&args.output)?;
    let written = {
        let out = file.writer();
        let mut sink = |t: rcal::data::Transition| write_transition(out, &t);
        match args.policy {
            PolicyName::Expert => {
                let expert = rcal::solve::policy_iteration(&mdp, &Default::default())?;
                let pi = rcal::policy::DeterministicPolicy::new(expert.policy, mdp.num_actions())
                    .map_err(|e| rcal::Error::Other(e.to_string()))?;
                let (n, l) = (args.trajectories, args.length);
                sample_trajectories_with(&mdp, &pi, n, l, 0, &mut rng, &mut sink)
            }
            PolicyName::Random => {
                let pi = UniformPolicy {
                    num_actions: mdp.num_actions(),
                };
                let (n, l) = (args.trajectories, args.length);
                sample_trajectories_with(&mdp, &pi, n, l, 0, &mut rng, &mut sink)
            }
        }
    };
    written.map_err(|e| rcal::Error::io(&args.output, e))?;
    file.commit()?;
    super::note(format_args!(
        "wrote {total} transitions ({} trajectories of {}) to {}",
        args.trajectories,
        args.length,
        args.output.display()
    ));
    Ok(())
}
