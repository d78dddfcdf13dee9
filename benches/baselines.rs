//! Benchmarks of the baselines: LSPI on the Highway (one-hot features) and on Garnets (Gaussian
//! ALD features), and the full SCIRL and relative-entropy fits on the Highway and on runs of
//! `garnet-random --preset paper`.
//!
//! Run briefly with `cargo bench --bench baselines -- --warm-up-time 1 --measurement-time 3`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rcal::algorithms::{Apprentice, Task};
use rcal::baselines::{
    AldParams, FeatureKind, Features, LinearSolver, Lspi, OneHotPairs, RelativeEntropyParams,
    Sample, ScirlParams, ald_pairs,
};
use rcal::data::{Demonstrations, sample_trajectories};
use rcal::env::{Garnet, GarnetParams, Highway};
use rcal::evaluation::Evaluator;
use rcal::experiments::{
    Environment, ExperimentConfig, ExperimentKind, Preset, StandardEnvironment, dataset,
};
use rcal::mdp::SparseMdp;
use rcal::policy::{DeterministicPolicy, UniformPolicy};
use rcal::rng::seeded;

/// `k` expert trajectories of length `h` and 100 random ones of length 10 (the paper's `D_P`).
fn demos(mdp: &SparseMdp, expert: Vec<usize>, k: usize, h: usize, seed: u64) -> Demonstrations {
    let na = mdp.num_actions();
    let pi = DeterministicPolicy::new(expert, na).unwrap();
    let mut rng = seeded(seed);
    let e = sample_trajectories(mdp, &pi, k, h, 0, &mut rng);
    let x = sample_trajectories(
        mdp,
        &UniformPolicy { num_actions: na },
        100,
        10,
        k,
        &mut rng,
    );
    Demonstrations::new(e, x).unwrap()
}

/// `D_P` labelled with the true reward.
fn samples(mdp: &SparseMdp, demos: &Demonstrations) -> Vec<Sample> {
    demos
        .dynamics()
        .map(|t| Sample {
            state: t.state,
            action: t.action,
            next_state: t.next_state,
            reward: mdp.rewards()[mdp.pair(t.state, t.action)],
        })
        .collect()
}

fn highway(c: &mut Criterion) {
    let hw = Highway::default();
    let mdp = hw.sparse();
    let expert = hw.expert().unwrap().policy;
    // highway-random at H_E = 50: 5 x 50 expert + 100 x 10 random = 1,250 transitions
    let d = demos(&mdp, expert, 5, 50, 1);
    let s = samples(&mdp, &d);
    let phi = OneHotPairs {
        num_states: 729,
        num_actions: 5,
    };
    let x = mdp.features().view();
    c.bench_function("lspi_highway_onehot_1250", |b| {
        b.iter(|| Lspi::default().solve(&phi, x, 5, 0.99, &s).unwrap())
    });
    let task = Task::new(&mdp);
    let scirl = ScirlParams {
        features: FeatureKind::OneHot,
        ..ScirlParams::default()
    };
    c.bench_function("scirl_fit_highway_1250", |b| {
        b.iter(|| scirl.fit(&task, &d, &mut seeded(0)).unwrap())
    });
    let re = RelativeEntropyParams {
        features: FeatureKind::OneHot,
        ..RelativeEntropyParams::default()
    };
    c.bench_function("re_fit_highway_1250", |b| {
        b.iter(|| re.fit(&task, &d, &mut seeded(0)).unwrap())
    });
}

fn garnets(c: &mut Criterion) {
    let mut group = c.benchmark_group("lspi_garnet_ald_1400");
    // two draws of the paper's generator: a mid-sized Garnet (630 states, 2 actions) and a
    // large one (17,640 states, 2 actions); 1 x 400 expert + 100 x 10 random = 1,400 samples
    for seed in [3u64, 0] {
        let g = Garnet::new(&GarnetParams::default(), seed).unwrap();
        let mdp = g.sparse();
        let na = mdp.num_actions();
        let d = demos(mdp, g.expert().unwrap().policy, 1, 400, seed);
        let s = samples(mdp, &d);
        let x = mdp.features().view();
        let m = ald_pairs(x, na, &d, &AldParams::default()).unwrap().dim();
        let id = format!("seed{seed}_states{}_features{m}", mdp.num_states());
        group.bench_function(BenchmarkId::from_parameter(&id), |b| {
            b.iter(|| {
                let phi = ald_pairs(x, na, &d, &AldParams::default()).unwrap();
                Lspi::default().solve(&phi, x, na, 0.99, &s).unwrap()
            })
        });
        // the same LSPI by GMRES, preconditioned by the block-diagonal Phi^T Phi + ridge I
        let krylov = Lspi {
            solver: LinearSolver::Krylov,
            ..Lspi::default()
        };
        group.bench_function(BenchmarkId::new("krylov", &id), |b| {
            b.iter(|| {
                let phi = ald_pairs(x, na, &d, &AldParams::default()).unwrap();
                krylov.solve(&phi, x, na, 0.99, &s).unwrap()
            })
        });
    }
    group.finish();
}

/// The whole SCIRL and RE fits (ALD features, the IRL step, LSPI and the greedy policy over
/// every state) of runs of `garnet-random --preset paper`, on the experiment's own datasets:
/// `(garnet, H_E, dataset)`, with 1 x `H_E` expert + 100 x 10 random transitions.
fn garnet_fits(c: &mut Criterion) {
    let config = ExperimentConfig::preset(ExperimentKind::GarnetRandom, Preset::Paper);
    let env = StandardEnvironment::of(&config);
    let mut group = c.benchmark_group("irl_fit_garnet_random");
    for (g, h_e, d) in [(5usize, 400usize, 80usize), (54, 50, 43)] {
        let mdp = env.mdp(g, config.seed).unwrap();
        let expert = Evaluator::new(&mdp).unwrap().expert().policy.clone();
        let expert = DeterministicPolicy::new(expert, mdp.num_actions()).unwrap();
        let demos = dataset(&config, &mdp, &expert, g, h_e, d).unwrap();
        let task = Task::new(&mdp);
        let fits: [(&str, Box<dyn Apprentice>); 2] = [
            (
                "scirl",
                Box::new(ScirlParams {
                    features: FeatureKind::Gaussian,
                    ..ScirlParams::default()
                }),
            ),
            (
                "re",
                Box::new(RelativeEntropyParams {
                    features: FeatureKind::Gaussian,
                    ..RelativeEntropyParams::default()
                }),
            ),
        ];
        for (name, a) in fits {
            let id = format!("{name}_garnet{g}_states{}_he{h_e}", mdp.num_states());
            group.bench_function(BenchmarkId::from_parameter(id), |b| {
                b.iter(|| {
                    let model = a.fit(&task, &demos, &mut seeded(0)).unwrap();
                    model.policy(&task).unwrap()
                })
            });
        }
    }
    group.finish();
}

/// The kernel that bounds LSPI on Gaussian features: one dense LU with partial pivoting of an
/// `m x m` matrix (`2 m^3 / 3` flops), at the sizes of the Garnet runs' feature sets.
fn dense_lu(c: &mut Criterion) {
    let mut group = c.benchmark_group("dense_lu");
    for m in [400usize, 800] {
        let a = faer::Mat::<f64>::from_fn(m, m, |i, j| {
            let h = ((i * 31 + j * 17) % 101) as f64 / 101.0;
            if i == j { h + m as f64 } else { h }
        });
        group.bench_function(BenchmarkId::from_parameter(m), |b| {
            b.iter(|| a.partial_piv_lu())
        });
        let a32 = faer::Mat::<f32>::from_fn(m, m, |i, j| a[(i, j)] as f32);
        group.bench_function(BenchmarkId::new("f32", m), |b| {
            b.iter(|| a32.partial_piv_lu())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).without_plots();
    targets = highway, garnets, garnet_fits, dense_lu
}
criterion_main!(benches);
