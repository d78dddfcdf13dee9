//! The booster-based apprentices: RCAL, boosted classification, the classification tree.
//!
//! [`Rcal`] is the configuration-driven booster (every part chosen by name through the
//! [`Registry`](crate::registry::Registry)); [`TreeClassifier`] is the plain classification-tree
//! baseline. The traits they implement ([`Apprentice`], [`Scorer`]) and the fitted model live in
//! [`crate::model`], and are re-exported here.

mod rcal;
mod tree;

pub use rcal::{
    BoostLearner, POWER_DECAY, Parts, Rcal, RcalParams, Typed, builtin, merge_points,
    no_builtin_options,
};
pub use tree::{TreeClassifier, TreeClassifierParams};

pub use crate::mdp::Task;
pub use crate::model::{Apprentice, FittedModel, Scorer, TabularScorer, parse_params};
