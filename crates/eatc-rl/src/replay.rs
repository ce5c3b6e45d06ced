//! The goal-conditioned replay buffer: a preallocated ring of flat `f32`
//! arrays.
//!
//! Every field lives in one contiguous array of `capacity × dim` floats,
//! reserved once in [`ReplayBuffer::new`]; [`ReplayBuffer::push`] appends
//! into the reservation until the ring is full, then overwrites the oldest
//! row, and [`ReplayBuffer::sample_into`] gathers uniformly sampled rows into
//! a caller-owned, reusable [`Batch`]. Neither allocates.
//!
//! ## Memory
//! The reservation is address space: the OS commits a page when a push
//! first writes it, so a buffer uses memory in proportion to the rows it
//! holds. [`ReplayBuffer::new`] refuses a buffer whose arrays would exceed
//! [`MAX_REPLAY_BYTES`] (or overflow `usize`) and turns an allocator refusal
//! into [`RlError::ReplayTooLarge`], so an oversized `buffer_capacity` is an
//! error naming the capacity, the row width and the bytes, never an
//! allocation abort.
//!
//! ## Terminal, truncated and the final observation
//! Each transition keeps its *own* `next_obs` (the buffer does not infer it
//! from the following row), so at a truncation or an automatic reset the
//! caller stores the **true final observation** of the episode, not the first
//! observation of the next one. Only `terminated` cuts bootstrapping: the
//! batch's `done` is `1.0` for true terminals and `0.0` for truncations, and
//! the learners compute `y = r + γ (1 − done) V(s')`.

use crate::error::RlError;
use eatc_core::Rng;
use rand::Rng as _;

/// The largest replay buffer [`ReplayBuffer::new`] accepts, in bytes of its
/// arrays: 64 GiB (the paper's 1e6 gridworld transitions take about 2.7 GB).
pub const MAX_REPLAY_BYTES: u64 = 64 << 30;

/// Floats stored per transition: `obs` and `next_obs`, the action, the goal,
/// reward, terminated and truncated.
fn row_floats(obs_dim: usize, action_dim: usize, goal_dim: usize) -> Option<usize> {
    obs_dim
        .checked_mul(2)?
        .checked_add(action_dim)?
        .checked_add(goal_dim)?
        .checked_add(3)
}

/// An empty vector with room for exactly `n` floats, or `None` when the
/// allocator refuses.
fn reserve(n: usize) -> Option<Vec<f32>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).ok()?;
    Some(v)
}

/// One transition as the caller hands it to [`ReplayBuffer::push`]:
/// `eatc-core`'s, the type the trainer hands every agent. `obs` and
/// `next_obs` are what the learner sees (for a goal-conditioned agent they
/// already contain the goal); `goal` is stored separately when the buffer has
/// a goal dimension (for relabelling or analysis).
pub use eatc_core::Transition;

/// A sampled minibatch, row-major (`size × dim`). Allocate once with
/// [`Batch::new`] (or [`ReplayBuffer::new_batch`]) and refill it with
/// [`ReplayBuffer::sample_into`].
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Rows in the batch.
    pub size: usize,
    /// Observations, `size × obs_dim`.
    pub obs: Vec<f32>,
    /// Actions, `size × action_dim`.
    pub actions: Vec<f32>,
    /// Rewards, `size`.
    pub rewards: Vec<f32>,
    /// Next observations, `size × obs_dim`.
    pub next_obs: Vec<f32>,
    /// `1.0` for a true terminal, else `0.0` (truncations are not done).
    pub dones: Vec<f32>,
    /// `1.0` where the transition was truncated (informational).
    pub truncated: Vec<f32>,
    /// Sub-goals, `size × goal_dim`.
    pub goals: Vec<f32>,
    /// Ring indices the rows were drawn from.
    pub indices: Vec<usize>,
}

impl Batch {
    /// A zeroed batch of `size` rows for the given dimensions.
    pub fn new(size: usize, obs_dim: usize, action_dim: usize, goal_dim: usize) -> Self {
        Batch {
            size,
            obs: vec![0.0; size * obs_dim],
            actions: vec![0.0; size * action_dim],
            rewards: vec![0.0; size],
            next_obs: vec![0.0; size * obs_dim],
            dones: vec![0.0; size],
            truncated: vec![0.0; size],
            goals: vec![0.0; size * goal_dim],
            indices: vec![0; size],
        }
    }
}

/// A preallocated ring buffer of transitions (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    action_dim: usize,
    goal_dim: usize,
    /// Next write position.
    pos: usize,
    /// Number of valid rows (`<= capacity`).
    len: usize,
    /// Total pushes since creation (for counters and checkpoints).
    pushed: u64,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
    truncated: Vec<f32>,
    goals: Vec<f32>,
}

impl ReplayBuffer {
    /// Reserve a buffer of `capacity` transitions. The reservation costs
    /// address space, not memory, until the ring fills (see the module
    /// docs). Errors with [`RlError::ReplayTooLarge`] when the arrays would
    /// exceed [`MAX_REPLAY_BYTES`] or the allocator refuses them. Panics on
    /// `capacity == 0` (the configs reject it first).
    pub fn new(
        capacity: usize,
        obs_dim: usize,
        action_dim: usize,
        goal_dim: usize,
    ) -> Result<Self, RlError> {
        assert!(capacity > 0, "ReplayBuffer: capacity must be > 0");
        let row = row_floats(obs_dim, action_dim, goal_dim).unwrap_or(usize::MAX);
        let bytes = (capacity as u128)
            .saturating_mul(row as u128)
            .saturating_mul(4);
        let too_large = |reason| RlError::ReplayTooLarge {
            capacity,
            row_floats: row,
            bytes,
            reason,
        };
        if bytes > u128::from(MAX_REPLAY_BYTES) || bytes > usize::MAX as u128 {
            return Err(too_large(
                "over the limit of 68719476736 bytes (64 GiB, eatc_rl::replay::MAX_REPLAY_BYTES)",
            ));
        }
        // `bytes` fits `usize`, so none of these products overflows
        let arrays = (|| {
            Some(ReplayBuffer {
                capacity,
                obs_dim,
                action_dim,
                goal_dim,
                pos: 0,
                len: 0,
                pushed: 0,
                obs: reserve(capacity * obs_dim)?,
                actions: reserve(capacity * action_dim)?,
                rewards: reserve(capacity)?,
                next_obs: reserve(capacity * obs_dim)?,
                terminated: reserve(capacity)?,
                truncated: reserve(capacity)?,
                goals: reserve(capacity * goal_dim)?,
            })
        })();
        arrays.ok_or_else(|| too_large("the allocator could not reserve them"))
    }

    /// Maximum number of transitions held.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether the buffer holds no transition.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Total number of transitions ever pushed.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action dimension (1 for a discrete action).
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }
    /// Sub-goal dimension.
    pub fn goal_dim(&self) -> usize {
        self.goal_dim
    }

    /// A batch of `size` rows shaped for this buffer.
    pub fn new_batch(&self, size: usize) -> Batch {
        Batch::new(size, self.obs_dim, self.action_dim, self.goal_dim)
    }

    /// Store a transition, overwriting the oldest once full. Panics if a
    /// slice length does not match the buffer's dimensions (contract
    /// violation). A buffer without a goal dimension ignores `t.goal`.
    pub fn push(&mut self, t: &Transition<'_>) {
        assert_eq!(t.obs.len(), self.obs_dim, "ReplayBuffer::push: obs length");
        assert_eq!(
            t.next_obs.len(),
            self.obs_dim,
            "ReplayBuffer::push: next_obs length"
        );
        assert_eq!(
            t.action.len(),
            self.action_dim,
            "ReplayBuffer::push: action length"
        );
        if self.goal_dim > 0 {
            assert_eq!(
                t.goal.len(),
                self.goal_dim,
                "ReplayBuffer::push: goal length"
            );
        }
        let i = self.pos;
        let (o, a, g) = (self.obs_dim, self.action_dim, self.goal_dim);
        let terminated = f32::from(u8::from(t.terminated));
        let truncated = f32::from(u8::from(t.truncated));
        if self.len < self.capacity {
            // filling: append into the reservation (`pos == len` until full)
            self.obs.extend_from_slice(t.obs);
            self.next_obs.extend_from_slice(t.next_obs);
            self.actions.extend_from_slice(t.action);
            if g > 0 {
                self.goals.extend_from_slice(t.goal);
            }
            self.rewards.push(t.reward);
            self.terminated.push(terminated);
            self.truncated.push(truncated);
        } else {
            self.obs[i * o..(i + 1) * o].copy_from_slice(t.obs);
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(t.next_obs);
            self.actions[i * a..(i + 1) * a].copy_from_slice(t.action);
            if g > 0 {
                self.goals[i * g..(i + 1) * g].copy_from_slice(t.goal);
            }
            self.rewards[i] = t.reward;
            self.terminated[i] = terminated;
            self.truncated[i] = truncated;
        }
        self.pos = (self.pos + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.pushed += 1;
    }

    /// Fill `batch` with `batch.size` rows drawn uniformly with replacement.
    /// Errors if the buffer is empty.
    pub fn sample_into(&self, rng: &mut Rng, batch: &mut Batch) -> Result<(), RlError> {
        if self.len == 0 {
            return Err(RlError::EmptyBuffer);
        }
        assert_eq!(
            batch.obs.len(),
            batch.size * self.obs_dim,
            "sample_into: batch shaped for another buffer"
        );
        for k in 0..batch.size {
            batch.indices[k] = rng.random_range(0..self.len);
        }
        self.gather_into(batch);
        Ok(())
    }

    /// Fill `batch` from the ring indices already in `batch.indices`.
    pub fn gather_into(&self, batch: &mut Batch) {
        let (o, a, g) = (self.obs_dim, self.action_dim, self.goal_dim);
        for k in 0..batch.size {
            let i = batch.indices[k];
            assert!(i < self.len, "gather_into: index {i} >= len {}", self.len);
            batch.obs[k * o..(k + 1) * o].copy_from_slice(&self.obs[i * o..(i + 1) * o]);
            batch.next_obs[k * o..(k + 1) * o].copy_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            batch.actions[k * a..(k + 1) * a].copy_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.goals[k * g..(k + 1) * g].copy_from_slice(&self.goals[i * g..(i + 1) * g]);
            batch.rewards[k] = self.rewards[i];
            batch.dones[k] = self.terminated[i];
            batch.truncated[k] = self.truncated[i];
        }
    }

    /// Read back transition `i` (`i < len`, ring order) as owned vectors:
    /// `(obs, action, reward, next_obs, terminated, truncated, goal)`.
    pub fn get(&self, i: usize) -> StoredTransition {
        assert!(
            i < self.len,
            "ReplayBuffer::get: index {i} >= len {}",
            self.len
        );
        let (o, a, g) = (self.obs_dim, self.action_dim, self.goal_dim);
        StoredTransition {
            obs: self.obs[i * o..(i + 1) * o].to_vec(),
            action: self.actions[i * a..(i + 1) * a].to_vec(),
            reward: self.rewards[i],
            next_obs: self.next_obs[i * o..(i + 1) * o].to_vec(),
            terminated: self.terminated[i] != 0.0,
            truncated: self.truncated[i] != 0.0,
            goal: self.goals[i * g..(i + 1) * g].to_vec(),
        }
    }

    /// The valid rows as named flat arrays, for checkpoints:
    /// `(name, row width, data)` in ring order `0..len`.
    pub(crate) fn arrays(&self) -> [(&'static str, usize, &[f32]); 7] {
        let n = self.len;
        let (o, a, g) = (self.obs_dim, self.action_dim, self.goal_dim);
        [
            ("obs", o, &self.obs[..n * o]),
            ("actions", a, &self.actions[..n * a]),
            ("rewards", 1, &self.rewards[..n]),
            ("next_obs", o, &self.next_obs[..n * o]),
            ("terminated", 1, &self.terminated[..n]),
            ("truncated", 1, &self.truncated[..n]),
            ("goals", g, &self.goals[..n * g]),
        ]
    }

    /// Ring position and counters, for checkpoints.
    pub(crate) fn cursor(&self) -> (usize, usize, u64) {
        (self.pos, self.len, self.pushed)
    }

    /// Restore rows and counters saved by [`ReplayBuffer::arrays`] /
    /// [`ReplayBuffer::cursor`]: `fill(name, array)` appends the saved rows
    /// of `name` to the emptied `array` (its reservation is kept). The
    /// caller has checked the shapes.
    pub(crate) fn restore(
        &mut self,
        pos: usize,
        len: usize,
        pushed: u64,
        mut fill: impl FnMut(&'static str, &mut Vec<f32>),
    ) {
        let (o, a, g) = (self.obs_dim, self.action_dim, self.goal_dim);
        for (array, name, width) in [
            (&mut self.obs, "obs", o),
            (&mut self.actions, "actions", a),
            (&mut self.rewards, "rewards", 1),
            (&mut self.next_obs, "next_obs", o),
            (&mut self.terminated, "terminated", 1),
            (&mut self.truncated, "truncated", 1),
            (&mut self.goals, "goals", g),
        ] {
            // the reservation is kept: clearing does not free it
            array.clear();
            fill(name, array);
            assert_eq!(array.len(), len * width, "ReplayBuffer::restore: {name}");
        }
        self.pos = pos;
        self.len = len;
        self.pushed = pushed;
    }
}

/// An owned copy of one stored transition ([`ReplayBuffer::get`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTransition {
    /// Observation.
    pub obs: Vec<f32>,
    /// Action.
    pub action: Vec<f32>,
    /// Reward.
    pub reward: f32,
    /// The stored (true) next observation.
    pub next_obs: Vec<f32>,
    /// True terminal.
    pub terminated: bool,
    /// Time-limit truncation.
    pub truncated: bool,
    /// Sub-goal.
    pub goal: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn push_n(buf: &mut ReplayBuffer, n: usize) {
        for k in 0..n {
            let x = k as f32;
            buf.push(&Transition {
                obs: &[x, x],
                action: &[x * 10.0],
                reward: x,
                next_obs: &[x + 0.5, x + 0.5],
                terminated: k % 3 == 0,
                truncated: k % 3 == 1,
                goal: &[-x],
            });
        }
    }

    #[test]
    fn ring_overwrites_oldest() {
        let mut buf = ReplayBuffer::new(4, 2, 1, 1).unwrap();
        push_n(&mut buf, 6);
        assert_eq!(buf.len(), 4);
        assert_eq!(buf.pushed(), 6);
        // Rows 0 and 1 were overwritten by transitions 4 and 5.
        assert_eq!(buf.get(0).reward, 4.0);
        assert_eq!(buf.get(1).reward, 5.0);
        assert_eq!(buf.get(2).reward, 2.0);
    }

    #[test]
    fn terminal_and_truncation_flags_and_final_obs_are_kept() {
        let mut buf = ReplayBuffer::new(8, 2, 1, 1).unwrap();
        push_n(&mut buf, 3);
        let t0 = buf.get(0);
        assert!(t0.terminated && !t0.truncated);
        let t1 = buf.get(1);
        assert!(!t1.terminated && t1.truncated);
        // The stored next_obs is the one given, not the next row's obs.
        assert_eq!(t1.next_obs, vec![1.5, 1.5]);
        assert_ne!(t1.next_obs, buf.get(2).obs);
        let mut batch = buf.new_batch(2);
        batch.indices.copy_from_slice(&[0, 1]);
        buf.gather_into(&mut batch);
        // A truncation does not cut bootstrapping: done only for terminals.
        assert_eq!(batch.dones, vec![1.0, 0.0]);
        assert_eq!(batch.truncated, vec![0.0, 1.0]);
        assert_eq!(batch.goals, vec![0.0, -1.0]);
    }

    #[test]
    fn sampling_is_uniform_and_in_range() {
        let mut buf = ReplayBuffer::new(10, 2, 1, 1).unwrap();
        push_n(&mut buf, 5);
        let mut rng = eatc_core::rng_from_seed(3);
        let mut batch = buf.new_batch(5000);
        buf.sample_into(&mut rng, &mut batch).unwrap();
        let mut counts = [0usize; 5];
        for k in 0..batch.size {
            let i = batch.indices[k];
            counts[i] += 1;
            assert_eq!(batch.rewards[k], i as f32);
            assert_eq!(batch.obs[2 * k], i as f32);
        }
        for c in counts {
            assert!((800..1200).contains(&c), "non-uniform counts {counts:?}");
        }
    }

    #[test]
    fn empty_buffer_sampling_is_an_error() {
        let buf = ReplayBuffer::new(4, 1, 1, 0).unwrap();
        let mut rng = eatc_core::rng_from_seed(0);
        let mut batch = buf.new_batch(2);
        assert!(matches!(
            buf.sample_into(&mut rng, &mut batch),
            Err(RlError::EmptyBuffer)
        ));
    }

    #[test]
    fn a_buffer_over_the_byte_limit_is_an_error_naming_capacity_and_bytes() {
        // a capacity the configs accept (1e8) times a wide observation
        let e = ReplayBuffer::new(100_000_000, 5_000, 1, 0).unwrap_err();
        assert!(matches!(e, RlError::ReplayTooLarge { .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("buffer_capacity = 100000000"), "{e}");
        assert!(e.contains("10004 floats"), "{e}");
        assert!(e.contains("4001600000000 bytes"), "{e}");
        // row widths whose product overflows usize are the same error
        let e = ReplayBuffer::new(usize::MAX / 2, usize::MAX / 2, 1, 0).unwrap_err();
        assert!(matches!(e, RlError::ReplayTooLarge { .. }), "{e:?}");
    }

    #[test]
    fn a_large_buffer_reserves_address_space_not_memory() {
        // 1e6 transitions of 100 floats: 0.8 GB reserved, and only the
        // rows pushed are written
        let mut buf = ReplayBuffer::new(1_000_000, 100, 1, 0).unwrap();
        for k in 0..3 {
            let row = vec![k as f32; 100];
            buf.push(&Transition {
                obs: &row,
                action: &[1.0],
                reward: k as f32,
                next_obs: &row,
                terminated: false,
                truncated: false,
                goal: &[],
            });
        }
        assert_eq!((buf.len(), buf.get(2).obs[0]), (3, 2.0));
        assert_eq!(buf.arrays()[0].2.len(), 3 * 100);
    }
}
