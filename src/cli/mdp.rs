//! `rcal mdp ...`

use std::path::PathBuf;

use clap::{Subcommand, ValueEnum};

use rcal::mdp::format;
use rcal::params::positive;
use rcal::solve::{self, PolicyIterationOptions, ValueIterationOptions};

/// `rcal mdp` subcommands.
#[derive(Debug, Subcommand)]
pub enum MdpCommand {
    /// Solve an MDP file (format rcal-mdp/1) and print its optimal values and policy as one line
    /// of JSON: {"values": [...], "policy": [...], "iterations": n}.
    ///
    /// policy[s] is the lowest-index optimal action of state s; iterations counts policy
    /// improvements (pi) or value-iteration sweeps (vi).
    Solve {
        /// The MDP file.
        file: PathBuf,
        /// The solver: exact policy iteration (pi) or value iteration (vi).
        #[arg(long, value_enum, default_value_t = Method::Pi)]
        method: Method,
        /// Accuracy, a finite number > 0. pi: the values are within tol * max(1, max|R| / (1 -
        /// gamma)) of the policy's exact values, default 1e-10; vi: the values are within tol of
        /// the optimal ones, default 1e-9.
        #[arg(long, allow_negative_numbers = true)]
        tol: Option<f64>,
    },
}

/// The solver of `rcal mdp solve`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Policy iteration with exact (GMRES) policy evaluation.
    Pi,
    /// Value iteration (Gauss-Seidel sweeps).
    Vi,
}

/// `{"values": [...], "policy": [...], "iterations": n}`, spaced as in the format spec, numbers in
/// their shortest round-trip form (as serde_json writes them).
fn solution_line(values: &[f64], policy: &[usize], iterations: usize) -> String {
    let mut line = String::with_capacity(24 * values.len() + 8 * policy.len() + 64);
    let mut floats = zmij::Buffer::new();
    let mut ints = itoa::Buffer::new();
    line.push_str("{\"values\": [");
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            line.push_str(", ");
        }
        // Solutions of validated MDPs are finite; `format` would print NaN as `NaN` (not JSON).
        line.push_str(floats.format(v));
    }
    line.push_str("], \"policy\": [");
    for (i, &a) in policy.iter().enumerate() {
        if i > 0 {
            line.push_str(", ");
        }
        line.push_str(ints.format(a));
    }
    line.push_str("], \"iterations\": ");
    line.push_str(ints.format(iterations));
    line.push('}');
    line
}

/// Run an `rcal mdp` subcommand.
pub fn run(command: MdpCommand) -> rcal::Result<()> {
    match command {
        MdpCommand::Solve { file, method, tol } => {
            if let Some(tol) = tol {
                positive("tol", tol)?;
            }
            let mdp = format::load(&file)?;
            let solution = match method {
                Method::Pi => {
                    let mut options = PolicyIterationOptions::default();
                    if let Some(tol) = tol {
                        options.evaluation.tolerance = tol;
                    }
                    solve::policy_iteration(&mdp, &options)?
                }
                Method::Vi => {
                    let mut options = ValueIterationOptions::default();
                    if let Some(tol) = tol {
                        options.tolerance = tol;
                    }
                    solve::value_iteration(&mdp, &options)?
                }
            };
            let mut line = solution_line(&solution.values, &solution.policy, solution.iterations);
            line.push('\n');
            super::print(&line)
        }
    }
}
