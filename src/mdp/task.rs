//! [`Task`]: what an apprentice may see of an MDP, and the [`Memo`] of work its fits share.

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::SparseMdp;

/// What an apprentice may see of the MDP: sizes, discount and state features.
///
/// The true reward is reachable through [`Task::true_rewards`] only for reference algorithms
/// (LSPI with the true reward); an apprentice that reads it, or the transition model, is
/// cheating.
///
/// A task may carry a [`Memo`] ([`Task::with_memo`]): work that several fits on the same data
/// share (the IRL baselines' features and LSPI's first factorisation), computed by the first fit
/// that needs it and read by the others. Results never depend on it.
#[derive(Debug, Clone, Copy)]
pub struct Task<'a> {
    mdp: &'a SparseMdp,
    memo: Option<&'a Memo>,
}

impl<'a> Task<'a> {
    /// The task of `mdp`.
    pub fn new(mdp: &'a SparseMdp) -> Self {
        Task { mdp, memo: None }
    }

    /// The same task with `memo` for the work its fits share (see [`Memo`]). A memo serves the
    /// fits of one MDP: its entries are keyed by their inputs, and the MDP's sizes are part of
    /// every key.
    pub fn with_memo(self, memo: &'a Memo) -> Self {
        Task {
            memo: Some(memo),
            ..self
        }
    }

    /// The task's memo, if it has one.
    pub fn memo(&self) -> Option<&'a Memo> {
        self.memo
    }

    /// What identifies the task's MDP in a [`MemoKey`]: its address and sizes (a memo serves
    /// one MDP, alive while the memo is).
    pub fn memo_data(&self) -> Vec<u64> {
        vec![
            std::ptr::from_ref(self.mdp) as usize as u64,
            self.num_states() as u64,
            self.num_actions() as u64,
            self.feature_dim() as u64,
        ]
    }
    /// The number of states.
    pub fn num_states(&self) -> usize {
        self.mdp.num_states()
    }
    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.mdp.num_actions()
    }
    /// The discount factor.
    pub fn gamma(&self) -> f64 {
        self.mdp.gamma()
    }
    /// The state features, one row per state.
    pub fn features(&self) -> &'a ndarray::Array2<f64> {
        self.mdp.features()
    }
    /// The length of a state's features.
    pub fn feature_dim(&self) -> usize {
        self.mdp.feature_dim()
    }
    /// The true reward, by pair. **For reference algorithms only.**
    pub fn true_rewards(&self) -> &'a [f64] {
        self.mdp.rewards()
    }
}

/// The key of a [`Memo`] entry: what the value is (and its parameters, as text) and the data it
/// was computed from (for example each transition's state, action and next state). Two keys are
/// the same entry only when both parts are equal: no hash stands for the data.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct MemoKey {
    /// What the value is, with its parameters.
    pub what: String,
    /// The data it was computed from.
    pub data: Vec<u64>,
}

/// A memo's value, of any type.
type Value = Arc<dyn Any + Send + Sync>;

/// Work shared by the fits of one dataset: values computed once, by the first fit that needs
/// them, and read by the next ones (the experiment runner gives the fits of each dataset one
/// memo, dropped after its last fit).
///
/// A value is keyed by its type and a [`MemoKey`] holding every input it depends on, so a hit
/// gives the very value the fit would have computed: a fit's results are the same with or
/// without a memo, bit for bit. The lock is not held while a value is computed (two fits that
/// race both compute it, and the first stored is kept).
#[derive(Default)]
pub struct Memo {
    /// By type, then key (a lookup borrows the key).
    entries: Mutex<HashMap<TypeId, HashMap<MemoKey, Value>>>,
    hits: std::sync::atomic::AtomicUsize,
}

impl std::fmt::Debug for Memo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Memo")
            .field("entries", &self.len())
            .field("hits", &self.hits())
            .finish()
    }
}

impl Memo {
    /// An empty memo.
    pub fn new() -> Self {
        Memo::default()
    }

    /// The number of values held.
    pub fn len(&self) -> usize {
        self.entries
            .lock()
            .map_or(0, |e| e.values().map(HashMap::len).sum())
    }

    /// How many lookups found their value (what the memo saved).
    pub fn hits(&self) -> usize {
        self.hits.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// `true` when it holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value of type `T` under `key`, if held.
    pub fn get<T: Any + Send + Sync>(&self, key: &MemoKey) -> Option<Arc<T>> {
        let entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let v = entries.get(&TypeId::of::<T>())?.get(key)?.clone();
        let v = v.downcast::<T>().ok()?;
        self.hits.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Some(v)
    }

    /// The value of type `T` under `key`: the one held, else `make()`'s, stored. An error of
    /// `make` is returned and nothing is stored.
    pub fn get_or_try_insert<T, E>(
        &self,
        key: MemoKey,
        make: impl FnOnce() -> Result<T, E>,
    ) -> Result<Arc<T>, E>
    where
        T: Any + Send + Sync,
    {
        if let Some(v) = self.get::<T>(&key) {
            return Ok(v);
        }
        let made = Arc::new(make()?);
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let held = entries
            .entry(TypeId::of::<T>())
            .or_default()
            .entry(key)
            .or_insert_with(|| made.clone() as Value)
            .clone();
        Ok(held.downcast::<T>().unwrap_or(made))
    }

    /// Store `value` under `key` (replacing a value of the same type and key).
    pub fn insert<T: Any + Send + Sync>(&self, key: MemoKey, value: T) {
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        entries
            .entry(TypeId::of::<T>())
            .or_default()
            .insert(key, Arc::new(value));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(what: &str, data: &[u64]) -> MemoKey {
        MemoKey {
            what: what.into(),
            data: data.to_vec(),
        }
    }

    #[test]
    fn a_memo_computes_once_per_type_and_key_and_keeps_no_error() {
        let memo = Memo::new();
        let mut calls = 0;
        let mut get = |what: &str, data: &[u64]| -> Arc<u64> {
            memo.get_or_try_insert(key(what, data), || {
                calls += 1;
                Ok::<u64, ()>(data.iter().sum())
            })
            .unwrap()
        };
        assert_eq!(*get("sum", &[1, 2]), 3);
        assert_eq!(*get("sum", &[1, 2]), 3);
        // another key: its data, or its description
        assert_eq!(*get("sum", &[2, 1, 0]), 3);
        assert_eq!(*get("total", &[1, 2]), 3);
        assert_eq!(calls, 3);
        assert_eq!((memo.len(), memo.hits()), (3, 1));
        // the same key under another type is another value
        assert_eq!(memo.get::<i32>(&key("sum", &[1, 2])), None);
        // an error is returned and nothing stored
        let e = memo.get_or_try_insert::<u32, _>(key("bad", &[]), || Err("no"));
        assert_eq!(e.unwrap_err(), "no");
        assert_eq!(memo.len(), 3);
        memo.insert(key("sum", &[1, 2]), 7u64);
        assert_eq!(memo.get::<u64>(&key("sum", &[1, 2])).as_deref(), Some(&7));
    }
}
