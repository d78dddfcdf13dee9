//! RCAL on the Highway (gamma 0.99) with 5 expert trajectories of length 50 and `D_P = D_E`
//! (the paper's figure 1 at `H_E = 50`): it imitates the expert well, and better than boosted
//! classification (RCAL with `lambda = 0`), as the paper reports.
//!
//! Over 100 datasets (seeds `stream(2014, [k])`), RCAL's mean T is 0.12 (std 0.16), boosted
//! classification's 0.18 (std 0.22); the spread across datasets is large (one dataset sees only
//! 20 to 40 distinct states), so the test averages 30 of them.

use rcal::algorithms::Task;
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::Highway;
use rcal::evaluation::Evaluator;
use rcal::policy::DeterministicPolicy;
use rcal::registry::build;

#[test]
fn rcal_imitates_the_highway_expert() {
    let mdp = Highway::new(0.99).unwrap().sparse();
    let task = Task::new(&mdp);
    let evaluator = Evaluator::new(&mdp).unwrap();
    let expert = DeterministicPolicy::new(evaluator.expert().policy.clone(), 5).unwrap();
    let none = serde_json::Map::new();
    let (rcal, boosted) = (
        build("rcal", &none).unwrap(),
        build("boosted", &none).unwrap(),
    );
    let datasets = 30;
    let (mut t_rcal, mut t_boosted) = (Vec::new(), Vec::new());
    for k in 0..datasets {
        let mut rng = rcal::rng::stream(2014, &[k]);
        let demos = Demonstrations::new(
            sample_trajectories(&mdp, &expert, 5, 50, 0, &mut rng),
            vec![],
        )
        .unwrap();
        for (algo, out) in [(&rcal, &mut t_rcal), (&boosted, &mut t_boosted)] {
            let model = algo.fit(&task, &demos, &mut rng).unwrap();
            out.push(
                evaluator
                    .criterion(model.policy(&task).unwrap().actions())
                    .unwrap(),
            );
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (r, b) = (mean(&t_rcal), mean(&t_boosted));
    assert!(
        r < 0.2,
        "RCAL's mean T = {r} over {datasets} datasets: {t_rcal:?}"
    );
    assert!(
        r < b,
        "RCAL's mean T {r} is not below boosted classification's {b}"
    );
}
