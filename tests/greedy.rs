//! The scripted gridworld agent of the learning checks that train the
//! planner or the generator against a fixed controller (included with
//! `#[path]` by `planner_learning.rs` and `generator_learning.rs`).

use eatc_core::{ActMode, Agent, Rng, Stats, TrainError, Transition};

/// Greedy: reduce the larger of |dx|, |dy| (read from the input's
/// `goal − achieved` tail); next to the target, try picking up / placing.
#[derive(Default)]
pub struct Greedy {
    t: usize,
}

impl Agent for Greedy {
    fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        self.t += 1;
        let (dx, dy) = (input[input.len() - 2], input[input.len() - 1]);
        // actions: 0 W, 1 E, 2 N (+y), 3 S (−y), 4 pick up, 5 place
        let step = if dx.abs() >= dy.abs() {
            if dx < 0.0 {
                0
            } else {
                1
            }
        } else if dy > 0.0 {
            2
        } else {
            3
        };
        let adjacent = dx.abs() + dy.abs() <= 1.5;
        a[0] = match (adjacent, self.t % 3) {
            (true, 1) => 4.0,
            (true, 2) => 5.0,
            _ => step as f32,
        };
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}
