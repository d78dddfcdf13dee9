//! Slurm job arrays: the shard of an array task, and its CPUs, from the job's environment.
//!
//! The convention: **the array's task ids are the shard numbers**, 1 to `N`. An array
//! `sbatch --array=1-N` runs every shard; `--shard auto` in each task reads `I` from
//! `SLURM_ARRAY_TASK_ID` and `N` from `SLURM_ARRAY_TASK_COUNT`. To rerun some shards of `N`
//! (`sbatch --array=3,5`), the array no longer says `N`: give it, `--shard auto/N`.
//!
//! Both functions take the environment as a lookup (`|name| std::env::var(name).ok()` in the
//! command line), so they can be checked without changing the process's environment.

use super::ExperimentError;
use super::config::Shard;

/// The array variables, as Slurm sets them in every task of an array job.
const TASK_ID: &str = "SLURM_ARRAY_TASK_ID";
const TASK_MIN: &str = "SLURM_ARRAY_TASK_MIN";
const TASK_MAX: &str = "SLURM_ARRAY_TASK_MAX";
const TASK_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// Set by `sbatch --cpus-per-task`.
const CPUS_PER_TASK: &str = "SLURM_CPUS_PER_TASK";

fn invalid(message: String) -> ExperimentError {
    ExperimentError::Invalid(message)
}

/// Read variable `name` as a number (`None` when unset).
fn number(
    env: &dyn Fn(&str) -> Option<String>,
    name: &str,
    flag: &str,
) -> Result<Option<usize>, ExperimentError> {
    match env(name) {
        None => Ok(None),
        Some(v) => v.trim().parse().map(Some).map_err(|_| {
            invalid(format!(
                "{flag}: {name}={v:?} is not a non-negative integer"
            ))
        }),
    }
}

/// The shard of this Slurm array task: `I = SLURM_ARRAY_TASK_ID` of
/// `N = count.unwrap_or(SLURM_ARRAY_TASK_COUNT)`.
///
/// Refused, with a message naming the variables: outside an array job (`SLURM_ARRAY_TASK_ID`
/// unset); without `count`, an array other than `1-N` (every id from 1 to
/// `SLURM_ARRAY_TASK_COUNT`: `SLURM_ARRAY_TASK_MIN = 1`, `SLURM_ARRAY_TASK_MAX = N`); with `count`,
/// a task id outside `1..=count`; values that are not numbers, or contradict each other
/// (`MIN <= ID <= MAX`, `COUNT <= MAX - MIN + 1`).
pub fn shard_from_slurm(
    env: &dyn Fn(&str) -> Option<String>,
    count: Option<usize>,
) -> Result<Shard, ExperimentError> {
    let flag = match count {
        Some(n) => format!("--shard auto/{n}"),
        None => "--shard auto".to_string(),
    };
    let Some(id) = number(env, TASK_ID, &flag)? else {
        return Err(invalid(format!(
            "{flag}: not in a Slurm array job ({TASK_ID} is not set): submit with sbatch --array=1-N, or give the shard as --shard I/N"
        )));
    };
    let min = number(env, TASK_MIN, &flag)?;
    let max = number(env, TASK_MAX, &flag)?;
    let tasks = number(env, TASK_COUNT, &flag)?;
    if let (Some(lo), Some(hi)) = (min, max) {
        if !(lo <= id && id <= hi) {
            return Err(invalid(format!(
                "{flag}: inconsistent Slurm array: {TASK_ID}={id} is outside {TASK_MIN}={lo} to {TASK_MAX}={hi}"
            )));
        }
        if let Some(c) = tasks
            && (c == 0 || c > hi - lo + 1)
        {
            return Err(invalid(format!(
                "{flag}: inconsistent Slurm array: {TASK_COUNT}={c} tasks cannot have ids {lo} to {hi}"
            )));
        }
    }
    match count {
        Some(n) => {
            if id == 0 || id > n {
                return Err(invalid(format!(
                    "{flag}: array task {id} is not a shard of {n} (the array's task ids are the shard numbers, 1 to {n})"
                )));
            }
            Shard::new(id, n)
        }
        None => {
            let (Some(lo), Some(hi), Some(n)) = (min, max, tasks) else {
                return Err(invalid(format!(
                    "{flag}: {TASK_ID} is set but not {TASK_MIN}, {TASK_MAX} and {TASK_COUNT}: give the number of shards, --shard auto/N"
                )));
            };
            if lo != 1 || hi != n {
                return Err(invalid(format!(
                    "{flag}: the array's task ids are the shard numbers, so it must be 1-N, not {lo}-{hi} with {n} task(s); to run some shards of N (sbatch --array=3,5), give N: --shard auto/N"
                )));
            }
            Shard::new(id, n)
        }
    }
}

/// The CPUs Slurm gave this task (`SLURM_CPUS_PER_TASK`), the default worker thread count inside
/// a job; `None` outside one (or when the job did not ask for `--cpus-per-task`). Refused when set
/// to something other than a positive integer.
pub fn cpus_from_slurm(
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<usize>, ExperimentError> {
    match env(CPUS_PER_TASK) {
        None => Ok(None),
        Some(v) => match v.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Some(n)),
            _ => Err(invalid(format!(
                "{CPUS_PER_TASK}={v:?} is not a positive number of CPUs (give --threads to override it)"
            ))),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> + use<> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    fn array(
        id: &str,
        min: &str,
        max: &str,
        count: &str,
    ) -> impl Fn(&str) -> Option<String> + use<> {
        env(&[
            (TASK_ID, id),
            (TASK_MIN, min),
            (TASK_MAX, max),
            (TASK_COUNT, count),
        ])
    }

    fn message(r: Result<Shard, ExperimentError>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn the_task_id_is_the_shard_number() {
        // Task 3 of sbatch --array=1-4.
        let e = array("3", "1", "4", "4");
        assert_eq!(
            shard_from_slurm(&e, None).unwrap(),
            Shard::new(3, 4).unwrap()
        );
        assert_eq!(
            shard_from_slurm(&e, Some(4)).unwrap(),
            Shard::new(3, 4).unwrap()
        );
        // sbatch --array=3 (a rerun of shard 3 of 4): the array says 1 task, the flag says 4.
        let rerun = array("3", "3", "3", "1");
        assert_eq!(
            shard_from_slurm(&rerun, Some(4)).unwrap(),
            Shard::new(3, 4).unwrap()
        );
        // A single-task array 1-1 is shard 1/1.
        assert_eq!(
            shard_from_slurm(&array("1", "1", "1", "1"), None).unwrap(),
            Shard::ALL
        );
    }

    #[test]
    fn outside_a_job_and_inconsistent_arrays_are_refused() {
        let none = env(&[]);
        assert!(message(shard_from_slurm(&none, None)).contains("not in a Slurm array job"));
        assert!(message(shard_from_slurm(&none, Some(4))).contains("--shard auto/4: not in"));
        // A rerun without N would silently be shard 1/1: refused, with the remedy.
        let m = message(shard_from_slurm(&array("3", "3", "3", "1"), None));
        assert!(
            m.contains("must be 1-N, not 3-3") && m.contains("--shard auto/N"),
            "{m}"
        );
        // A 0-based array.
        assert!(message(shard_from_slurm(&array("0", "0", "3", "4"), None)).contains("not 0-3"));
        // A sparse array (sbatch --array=1,3,5: 3 tasks, ids 1 to 5).
        assert!(message(shard_from_slurm(&array("3", "1", "5", "3"), None)).contains("not 1-5"));
        // Contradictions.
        let m = message(shard_from_slurm(&array("7", "1", "4", "4"), None));
        assert!(
            m.contains("inconsistent") && m.contains("SLURM_ARRAY_TASK_ID=7"),
            "{m}"
        );
        let m = message(shard_from_slurm(&array("2", "1", "4", "9"), None));
        assert!(m.contains("SLURM_ARRAY_TASK_COUNT=9 tasks"), "{m}");
        let m = message(shard_from_slurm(&array("x", "1", "4", "4"), None));
        assert!(m.contains("SLURM_ARRAY_TASK_ID=\"x\""), "{m}");
        // A task id beyond the given N.
        let m = message(shard_from_slurm(&array("5", "5", "5", "1"), Some(4)));
        assert!(m.contains("array task 5 is not a shard of 4"), "{m}");
        assert!(message(shard_from_slurm(&array("0", "0", "0", "1"), Some(4))).contains("task 0"));
        // Only the id: N must be given.
        let m = message(shard_from_slurm(&env(&[(TASK_ID, "2")]), None));
        assert!(m.contains("--shard auto/N"), "{m}");
        assert_eq!(
            shard_from_slurm(&env(&[(TASK_ID, "2")]), Some(2)).unwrap(),
            Shard::new(2, 2).unwrap()
        );
    }

    #[test]
    fn cpus_per_task() {
        assert_eq!(cpus_from_slurm(&env(&[])).unwrap(), None);
        assert_eq!(
            cpus_from_slurm(&env(&[(CPUS_PER_TASK, "4")])).unwrap(),
            Some(4)
        );
        for bad in ["0", "-1", "two", ""] {
            let m = cpus_from_slurm(&env(&[(CPUS_PER_TASK, bad)]))
                .unwrap_err()
                .to_string();
            assert!(
                m.contains("SLURM_CPUS_PER_TASK") && m.contains("--threads"),
                "{m}"
            );
        }
    }
}
