//! One RCAL fit on the Highway: 5 x 50 expert transitions plus 1,000 random ones (100 random
//! trajectories of length 10), 30 rounds of the default classification tree, and the greedy
//! policy over all 729 states. Also `D_P = D_E` alone, boosted classification, and a dataset
//! with 2,500 random transitions, whose merged training sets are about as large as the 1,000
//! random transitions' unmerged ones (one row per point mass, about 2 x 1,250 rows): the speed
//! of the same fit when every point mass is a row. The mean training rows per round of each
//! dataset are printed first.

use criterion::{Criterion, criterion_group, criterion_main};

use rcal::algorithms::{Apprentice, Task};
use rcal::boosting::History;
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::Highway;
use rcal::policy::{DeterministicPolicy, UniformPolicy};
use rcal::registry::Registry;

fn bench(c: &mut Criterion) {
    let mdp = Highway::new(0.99).unwrap().sparse();
    let task = Task::new(&mdp);
    let solution = rcal::solve::policy_iteration(&mdp, &Default::default()).unwrap();
    let expert = DeterministicPolicy::new(solution.policy, 5).unwrap();
    let mut rng = rcal::rng::seeded(1);
    let de = sample_trajectories(&mdp, &expert, 5, 50, 0, &mut rng);
    let dr = sample_trajectories(
        &mdp,
        &UniformPolicy { num_actions: 5 },
        100,
        10,
        5,
        &mut rng,
    );
    let many = sample_trajectories(
        &mdp,
        &UniformPolicy { num_actions: 5 },
        250,
        10,
        5,
        &mut rng,
    );
    let with_random = Demonstrations::new(de.clone(), dr).unwrap();
    let with_many_random = Demonstrations::new(de.clone(), many).unwrap();
    let expert_only = Demonstrations::new(de, vec![]).unwrap();
    let registry = Registry::builtin();
    let rcal = registry.rcal("rcal", &Default::default()).unwrap();
    let boosted = registry.rcal("boosted", &Default::default()).unwrap();
    for (name, demos) in [("1,000", &with_random), ("2,500", &with_many_random)] {
        let mut history = History::default();
        rcal.fit_observed(&task, demos, &mut rcal::rng::seeded(0), &mut history)
            .unwrap();
        let mean = history.rows.iter().sum::<usize>() as f64 / history.rows.len() as f64;
        eprintln!(
            "rcal, 250 expert + {name} random transitions: {mean:.0} training rows per round"
        );
    }

    let mut group = c.benchmark_group("highway");
    for (name, algo, demos) in [
        ("rcal_250_expert_1000_random", &rcal, &with_random),
        ("rcal_250_expert", &rcal, &expert_only),
        ("boosted_250_expert_1000_random", &boosted, &with_random),
        ("rcal_250_expert_2500_random", &rcal, &with_many_random),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let model = algo.fit(&task, demos, &mut rcal::rng::seeded(0)).unwrap();
                model.policy(&task).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
