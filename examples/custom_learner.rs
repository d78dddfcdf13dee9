//! A new weak learner, defined outside the crate: a weighted nearest-centroid classifier.
//!
//! For each action `a`, the learner keeps the weighted centroid of the state features of the
//! rows labelled `+1` and of those labelled `-1`; `k(x, a)` is the label of the nearer centroid
//! (`-1` on a tie or when action `a` had no rows). It is a classifier in the sense of
//! [`Rows`]: it fits the signs of the targets, weighted.
//!
//! Everything a weak learner needs is here: the learner (`WeakLearner`), its fitted model
//! (`WeakModel`, serialisable under its own typetag name so saved ensembles can hold it), and
//! the input checks (`Rows::validate`).
//!
//! Registered under the name `nearest-centroid`, it goes through every door the built-ins use:
//! this example is the full `rcal` command with it inside (`fit`, `evaluate`, `experiment`,
//! sweeps), e.g.
//!
//! `cargo run --release --example custom_learner -- experiment highway --set learner=nearest-centroid --he 20,50`

use std::process::ExitCode;

use rcal::registry::Registry;

#[path = "components/nearest_centroid.rs"]
mod nearest_centroid;
use nearest_centroid::NearestCentroid;

// The learner and its model are in `components/nearest_centroid.rs`; here is the full `rcal`
// command with it inside.

/// `rcal` with `nearest-centroid` among the weak learners, e.g.
/// `cargo run --release --example custom_learner -- experiment highway --set learner=nearest-centroid --he 20,50`.
fn main() -> ExitCode {
    let mut registry = Registry::builtin();
    registry.learner::<NearestCentroid>("nearest-centroid");
    rcal::cli::main(registry)
}
