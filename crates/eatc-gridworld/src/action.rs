//! The agent's discrete actions.

use crate::cell::Dir;
use serde::{Deserialize, Serialize};

/// One agent action; the action space is `Space::Discrete(6)` holding
/// [`Action::index`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// Turn to face the direction and step there if the cell is free
    /// (indices 0–3: west, east, north, south).
    Move(Dir),
    /// Pick up the object in the faced cell (index 4): a pickable object goes
    /// into the empty inventory; food is eaten.
    PickUp,
    /// Place the carried object into the faced cell (index 5): onto free floor
    /// it is dropped; onto a recipe partner the two combine.
    Place,
}

/// Number of actions.
pub const NUM_ACTIONS: usize = 6;

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; NUM_ACTIONS] = [
        Action::Move(Dir::West),
        Action::Move(Dir::East),
        Action::Move(Dir::North),
        Action::Move(Dir::South),
        Action::PickUp,
        Action::Place,
    ];

    /// Index in the discrete action space.
    pub const fn index(self) -> usize {
        match self {
            Action::Move(d) => d as usize,
            Action::PickUp => 4,
            Action::Place => 5,
        }
    }

    /// The action of an index; `None` when `i >= NUM_ACTIONS`.
    pub const fn from_index(i: usize) -> Option<Action> {
        if i < NUM_ACTIONS {
            Some(Self::ALL[i])
        } else {
            None
        }
    }

    /// The action as the one-`f32` value of the action space.
    pub fn to_f32(self) -> [f32; 1] {
        [self.index() as f32]
    }
}
