//! A new environment, defined outside the crate: slippery grid worlds (in
//! `components/grid_world.rs`), an [`Mdp`] and an [`Environment`] whose fields are its options.
//!
//! Without arguments, one grid world is converted to the sparse form, solved exactly, and its
//! optimal policy sampled:
//!
//! ```text
//! cargo run --release --example custom_env
//! ```
//!
//! With arguments, this is the full `rcal` command with the environment registered as
//! `grid-world`: the paper's protocol runs on it as on the Highway (expert by policy iteration,
//! every algorithm, sweeps, shards, `rcal tune`), its options set with `--env KEY=VALUE`:
//!
//! ```text
//! cargo run --release --example custom_env -- experiment grid-world --env width=8 --env random_goals=true --mdps 5 --he 10,20
//! ```

use std::process::ExitCode;

use rcal::data::sample_trajectories;
use rcal::environment::Environment;
use rcal::policy::DeterministicPolicy;
use rcal::registry::Registry;
use rcal::rng;
use rcal::solve::{PolicyIterationOptions, policy_iteration};

#[path = "components/grid_world.rs"]
mod grid_world;
use grid_world::GridWorld;

/// Solve one grid world and print its policy and an expert trajectory.
fn show() -> rcal::Result<()> {
    let world = GridWorld::default();
    let mdp = world.mdp(0, 0)?;
    let solution = policy_iteration(&mdp, &PolicyIterationOptions::default())?;

    println!("optimal policy (lowest-index action among ties), goal at the bottom right:");
    for row in solution.policy.chunks(world.width) {
        let arrows: Vec<&str> = row.iter().map(|&a| ["^", "v", "<", ">"][a]).collect();
        println!("  {}", arrows.join(" "));
    }
    println!("V(top left) = {:.4}", solution.values[0]);

    let expert = DeterministicPolicy::new(solution.policy, mdp.num_actions())?;
    let grid = world.grid(0, 0)?;
    let steps = sample_trajectories(&grid, &expert, 1, 10, 0, &mut rng::seeded(7));
    println!("one expert trajectory from a uniform start state (s, a, s'):");
    for t in &steps {
        println!(
            "  step {}: ({}, {}, {})",
            t.step, t.state, t.action, t.next_state
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    if std::env::args().len() > 1 {
        let mut registry = Registry::builtin();
        registry.environment::<GridWorld>("grid-world");
        return rcal::cli::main(registry);
    }
    match show() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
