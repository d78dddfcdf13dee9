//! The environment of `examples/custom_env.rs` (shared with `tests/environment_registry.rs`,
//! which includes this file): slippery grid worlds, one MDP per index.

use rand::RngCore;
use rcal::environment::Environment;
use rcal::mdp::{Mdp, SparseMdp};
use rcal::rng;
use serde::{Deserialize, Serialize};

/// A `width x height` grid. Actions 0..4 move up, down, left, right; a move succeeds with
/// probability `1 - slip`, else the agent stays put; walls stop it. Reward 1 per step spent in
/// the goal cell: the bottom-right corner, or, with `random_goals`, a cell drawn for each MDP
/// index from the experiment's seed. The state features are the cell's `(x, y)`.
///
/// Its fields are its options (`--env width=8`): `#[serde(default, deny_unknown_fields)]`, so
/// an option left out keeps its default and a misspelt one is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridWorld {
    /// Cells per row, `>= 1`.
    pub width: usize,
    /// Rows, `>= 1`.
    pub height: usize,
    /// The probability that a move fails, in `[0, 1)`.
    pub slip: f64,
    /// Draw each MDP's goal cell from the seed (a family of grid worlds) instead of the
    /// bottom-right corner.
    pub random_goals: bool,
}

impl Default for GridWorld {
    fn default() -> Self {
        GridWorld {
            width: 6,
            height: 4,
            slip: 0.2,
            random_goals: false,
        }
    }
}

/// One grid world with its goal: the [`Mdp`].
pub struct Grid<'a> {
    /// The options.
    pub world: &'a GridWorld,
    /// The goal cell.
    pub goal: usize,
}

impl Grid<'_> {
    fn target(&self, state: usize, action: usize) -> usize {
        let w = self.world;
        let (x, y) = (state % w.width, state / w.width);
        let (x, y) = match action {
            0 => (x, y.saturating_sub(1)),
            1 => (x, (y + 1).min(w.height - 1)),
            2 => (x.saturating_sub(1), y),
            _ => ((x + 1).min(w.width - 1), y),
        };
        y * w.width + x
    }
}

impl Mdp for Grid<'_> {
    fn num_states(&self) -> usize {
        self.world.width * self.world.height
    }
    fn num_actions(&self) -> usize {
        4
    }
    fn gamma(&self) -> f64 {
        0.95
    }
    fn reward(&self, state: usize, _action: usize) -> f64 {
        if state == self.goal { 1.0 } else { 0.0 }
    }
    fn successors(&self, state: usize, action: usize, out: &mut Vec<(usize, f64)>) {
        // Into a wall, both entries name `state`: the conversion merges them.
        out.push((self.target(state, action), 1.0 - self.world.slip));
        out.push((state, self.world.slip));
    }
    fn state_features(&self, state: usize) -> Vec<f64> {
        let w = self.world.width;
        vec![(state % w) as f64, (state / w) as f64]
    }
}

impl GridWorld {
    /// The grid world of MDP `index` under `seed` (its goal drawn from the stream
    /// `[index]` of `seed` with `random_goals`), checked.
    pub fn grid(&self, index: usize, seed: u64) -> rcal::Result<Grid<'_>> {
        if self.width == 0 || self.height == 0 || self.width * self.height < 2 {
            return Err(rcal::Error::Other(format!(
                "grid-world: width {} x height {} must make at least 2 cells",
                self.width, self.height
            )));
        }
        if !(0.0..1.0).contains(&self.slip) {
            return Err(rcal::Error::Other(format!(
                "grid-world: slip {} must be in [0, 1)",
                self.slip
            )));
        }
        let cells = self.width * self.height;
        let goal = if self.random_goals {
            (rng::stream(seed, &[index as u64]).next_u64() % cells as u64) as usize
        } else {
            cells - 1
        };
        Ok(Grid { world: self, goal })
    }
}

impl Environment for GridWorld {
    fn mdp(&self, index: usize, seed: u64) -> rcal::Result<SparseMdp> {
        Ok(SparseMdp::from_mdp(&self.grid(index, seed)?)?)
    }
}
