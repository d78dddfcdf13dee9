//! One RCAL fit on the Highway: 5 x 50 expert transitions plus 1,000 random ones (100 random
//! trajectories of length 10), 30 rounds of the default classification tree, and the greedy
//! policy over all 729 states. Also `D_P = D_E` alone, and boosted classification.

use criterion::{Criterion, criterion_group, criterion_main};

use rcal::algorithms::{Apprentice, Task};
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
    let with_random = Demonstrations::new(de.clone(), dr).unwrap();
    let expert_only = Demonstrations::new(de, vec![]).unwrap();
    let registry = Registry::builtin();
    let rcal = registry.rcal("rcal", &Default::default()).unwrap();
    let boosted = registry.rcal("boosted", &Default::default()).unwrap();

    let mut group = c.benchmark_group("highway");
    for (name, algo, demos) in [
        ("rcal_250_expert_1000_random", &rcal, &with_random),
        ("rcal_250_expert", &rcal, &expert_only),
        ("boosted_250_expert_1000_random", &boosted, &with_random),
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
