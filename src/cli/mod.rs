//! The command line as a library entry point (feature `cli`). Only this module prints; the rest
//! of the library reports through return values and observers.
//!
//! [`main`] takes the [`Registry`] every algorithm is built from, so a researcher's own binary
//! is the full `rcal` command with their components in it:
//!
//! ```no_run
//! fn main() -> std::process::ExitCode {
//!     let registry = rcal::registry::Registry::builtin();
//!     // registry.learner::<MyLearner>("my-learner"); ...
//!     rcal::cli::main(registry)
//! }
//! ```

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::registry::Registry;

/// `eprintln!` that never panics (a closed stderr is ignored): see [`output::note`].
macro_rules! eprintln {
    () => { $crate::cli::output::note(format_args!("")) };
    ($($arg:tt)*) => { $crate::cli::output::note(format_args!($($arg)*)) };
}

mod output;

pub(crate) use output::{note, print, print_line};

mod demos;
mod env;
mod experiment;
mod fit;
mod mdp;
pub mod select;
mod tune;

/// rcal: learning from demonstrations with reward-regularized classification (RCAL).
#[derive(Debug, Parser)]
#[command(name = "rcal", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Work with tabular MDP files: solve them.
    #[command(subcommand)]
    Mdp(mdp::MdpCommand),
    /// Run one of the paper's experiments, or its protocol on your own MDP file (`experiment mdp
    /// --mdp FILE.json`), or a sweep: parallel, resumable, shardable; writes
    /// runs.jsonl, summary.json, the table and the plots (with the `plot` feature).
    Experiment(Box<experiment::ExperimentArgs>),
    /// Tune every algorithm on validation datasets of its own (a grid per algorithm: --grid
    /// KEY=V1,V2,...), write the choice to chosen.json, then run the experiment at the chosen
    /// settings: resumable, shardable.
    Tune(Box<tune::TuneArgs>),
    /// Merge the runs of experiment folders (the shards of one configuration) into one summary,
    /// table and plots (with the `plot` feature).
    Summarize(experiment::SummarizeArgs),
    /// Pair the series of two experiment folders that drew the same datasets (a tuned run and an
    /// untuned one, an algorithm run in a folder of its own): T(first) - T(second), dataset by
    /// dataset, at every H_E both have.
    Compare(experiment::CompareArgs),
    /// The built-in environments (Highway, structured Garnets): export them, describe them.
    #[command(subcommand)]
    Env(env::EnvCommand),
    /// Sample demonstrations (expert or random trajectories) into a JSONL file.
    Demos(demos::DemosArgs),
    /// Fit an apprentice (rcal, boosted, tree, ...) on demonstrations; save the model as JSON.
    Fit(Box<fit::FitArgs>),
    /// Score a saved model on an MDP: print the criterion T and the mean values as JSON.
    Evaluate(fit::EvaluateArgs),
}

/// Parse the command line, run it with the algorithms of `registry`, and turn any error into a
/// one-line message and exit code 1.
pub fn main(registry: Registry) -> ExitCode {
    run(registry, std::env::args_os())
}

/// [`main`] on the arguments `args` (the first is the program's name), as from a command line:
/// `rcal::cli::run(registry, ["rcal", "experiment", "highway", "--dry-run"])`. Help and
/// version requests print and return success; a malformed command line prints clap's message
/// and returns its exit code (2).
pub fn run<I, T>(registry: Registry, args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // help and version go to stdout, errors to stderr, as `Cli::parse` does
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    let result = match cli.command {
        Command::Mdp(c) => mdp::run(c),
        Command::Experiment(a) => experiment::run(*a, &registry),
        Command::Tune(a) => tune::run(*a, &registry),
        Command::Summarize(a) => experiment::summarize(a),
        Command::Compare(a) => experiment::compare(a),
        Command::Env(c) => env::run(c),
        Command::Demos(a) => demos::run(a),
        Command::Fit(a) => fit::run_fit(*a, &registry),
        Command::Evaluate(a) => fit::run_evaluate(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if output::is_broken_pipe(&e) => ExitCode::from(output::BROKEN_PIPE_STATUS),
        Err(e) => {
            eprintln!("error: {}", one_line(&e.to_string()));
            ExitCode::FAILURE
        }
    }
}

/// Collapse a message onto one line.
fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}
