//! A new regulariser in a few lines, plugged into the booster and fitted on the Highway.
//!
//! `SquaredReward` penalises the mean **squared** empirical reward,
//! `W(q) = 1/N_P sum_j R_hat_j^2`, `R_hat_j = q(s_j, a_j) - gamma max_b q(s'_j, b)`, instead of the
//! paper's mean absolute value. Its subgradient is `2 R_hat_j / N_P` times that of `R_hat_j`,
//! which [`PointMasses::add_reward`] spreads on `(s_j, a_j)` and `(s'_j, b*_j)`.
//!
//! Run with `cargo run --release --example custom_regularizer`.

use rcal::algorithms::{FittedModel, Task};
use rcal::boosting::{Booster, PointMasses, Regularizer, RegularizerContext};
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::Highway;
use rcal::evaluation::Evaluator;
use rcal::learners::ClassificationTree;
use rcal::policy::DeterministicPolicy;

/// `W(q) = 1/N_P sum_j R_hat_j^2`.
#[derive(Debug)]
struct SquaredReward;

impl Regularizer for SquaredReward {
    fn value(&self, ctx: &RegularizerContext<'_>) -> f64 {
        let r = ctx.empirical_rewards();
        r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64
    }

    fn subgradient(&self, ctx: &RegularizerContext<'_>, masses: &mut PointMasses<'_>) {
        let n = ctx.len() as f64;
        for (j, &r) in ctx.empirical_rewards().iter().enumerate() {
            masses.add_reward(j, 2.0 * r / n);
        }
    }
}

fn main() -> rcal::Result<()> {
    let mdp = Highway::new(0.99)?.sparse();
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp)?;
    let expert = DeterministicPolicy::new(evaluator.expert().policy.clone(), mdp.num_actions())
        .expect("the expert's actions are in range");

    // The paper's RCAL (reward sparsity, lambda 0.1, 30 rounds), boosted classification
    // (lambda 0), and RCAL with the squared-reward penalty instead.
    let rcal = Booster::new(ClassificationTree::default());
    let boosted = rcal.clone().lambda(0.0);
    let squared = rcal.clone().with_regularizer(SquaredReward);
    let mut t = [Vec::new(), Vec::new(), Vec::new()];
    for dataset in 0..5u64 {
        // 5 expert trajectories of length 20, D_P = D_E
        let mut rng = rcal::rng::stream(7, &[dataset]);
        let demos = Demonstrations::new(
            sample_trajectories(&mdp, &expert, 5, 20, 0, &mut rng),
            vec![],
        )?;
        let ensembles = [
            rcal.fit(&task, &demos, &mut rcal::rng::seeded(0))?,
            boosted.fit(&task, &demos, &mut rcal::rng::seeded(0))?,
            squared.fit(&task, &demos, &mut rcal::rng::seeded(0))?,
        ];
        for (ensemble, out) in ensembles.into_iter().zip(t.iter_mut()) {
            let model = FittedModel::new("rcal", serde_json::json!({}), &task, Box::new(ensemble));
            out.push(evaluator.criterion(model.policy(&task)?.actions())?);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!("Highway, 5 x 20 expert transitions (D_P = D_E), 5 datasets: mean T");
    println!("  RCAL, reward sparsity |R_hat|     : {:.3}", mean(&t[0]));
    println!("  boosted classification (lambda 0) : {:.3}", mean(&t[1]));
    println!("  RCAL, squared reward R_hat^2      : {:.3}", mean(&t[2]));
    Ok(())
}
