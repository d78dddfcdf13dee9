//! The `lambda` ablation of protocol.md through the library API: RCAL with
//! `lambda` in 0, 0.01, 0.03, 0.1, 0.3, 1, 3 on the Highway with random trajectories, next to
//! boosted classification (RCAL with `lambda = 0` by definition: a reference line), with a
//! progress observer.
//!
//! `cargo run --release --example lambda_ablation [DATASETS]` (default 10; the paper uses 100).
//! Writes `results/lambda-ablation/` (runs.jsonl, summary.json, table.txt, plots `mean_t`,
//! `std_vs_mean`, `sweep`); rerunning resumes.

use std::sync::atomic::{AtomicUsize, Ordering};

use rcal::experiments::{
    Experiment, ExperimentConfig, ExperimentKind, PlanInfo, Preset, RunObserver, RunOptions,
    RunRecord, Sweep,
};
use serde_json::json;

/// Prints one line every 10% of the runs.
#[derive(Default)]
struct Every10Percent {
    total: AtomicUsize,
    done: AtomicUsize,
}

impl RunObserver for Every10Percent {
    fn experiment_started(&self, info: &PlanInfo) {
        self.total.store(info.to_run, Ordering::SeqCst);
        for a in &info.applies {
            eprintln!(
                "`{}` is swept on {:?}, fixed in {:?}",
                a.key, a.algorithms, a.fixed
            );
        }
        eprintln!(
            "{} runs to do ({} already done)",
            info.to_run, info.already_done
        );
    }
    fn run_finished(&self, _: &RunRecord) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let total = self.total.load(Ordering::SeqCst).max(1);
        if done * 10 / total != (done - 1) * 10 / total {
            eprintln!("{done}/{total} runs");
        }
    }
}

fn main() -> rcal::Result<()> {
    let datasets = std::env::args().nth(1).map_or(Ok(10), |s| s.parse());
    let datasets = datasets.map_err(|e| rcal::Error::Other(format!("DATASETS: {e}")))?;
    let mut config = ExperimentConfig::preset(ExperimentKind::HighwayRandom, Preset::Paper);
    config.datasets = datasets;
    config.horizons = vec![10, 50];
    config.algorithms = vec!["rcal".into(), "boosted".into()];
    let lambdas = [0.0, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0];
    config.sweeps = vec![Sweep::new(
        "lambda",
        lambdas.iter().map(|&l| json!(l)).collect(),
    )];
    let options = RunOptions::new("results/lambda-ablation");
    let summary = Experiment::new(config).run(&options, &Every10Percent::default())?;
    print!("{}", summary.table());
    Ok(())
}
