//! The `rcal` command: solve MDPs, export environments, sample demonstrations, fit and evaluate
//! apprentices, run the paper's experiments. A thin wrapper over the library's entry point
//! [`rcal::cli::main`] with the built-in registry.

use std::process::ExitCode;

fn main() -> ExitCode {
    rcal::cli::main(rcal::registry::Registry::builtin())
}
