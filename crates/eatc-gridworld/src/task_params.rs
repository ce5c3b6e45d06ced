//! The task parameters a curriculum may control besides θ (ALP-GMM "control
//! all", paper Table 11): the agent's start cell and the cells of the task's
//! key-step objects, as the flat vector
//!
//! - hunting: `[agent x, agent y, wood x, wood y, metal x, metal y, deer x, deer y]`,
//! - salad: `[agent x, agent y, lettuce x, lettuce y, tomato x, tomato y, plate x, plate y]`,
//! - scavenging: `[agent x, agent y, food x, food y, food x, food y]`
//!   (the predator is no key-step object and stays where the suite put it).
//!
//! Each coordinate lies in `[1, SIZE − 2]` (the interior) and is rounded to a
//! cell, the convention of the obstacle θ ([`crate::perturb`]). The values read
//! back are the phase targets as placed ([`GoalEnv::phase_endpoints`]): in
//! scavenging the food nearer the agent comes first, whatever the order given.
//!
//! A placement is valid under the rules of the suite's task generator
//! ([`crate::generate`]): every cell empty (no wall, tree, stone, predator or
//! other task object; the objects currently placed for the task are removed
//! first), no object on the agent's cell, in scavenging the agent at least
//! `predator_min_distance` (Manhattan) from the predator, and the BFS
//! feasibility check ([`crate::feasibility`]) passing. An invalid one is
//! rejected and leaves the state bit-identical.
//!
//! A valid one rebuilds the episode as the generator builds a start state on
//! the current obstacles: objects placed, nothing carried, facing north,
//! phase 0, running, only the start cell visited, the deer's leash centred on
//! its new cell, the phase targets recomputed. The step count, return,
//! dynamics RNG and the suite's [`TaskRef`](eatc_core::TaskRef) are kept (the
//! next reset reloads the suite's task); it is meant to be called right after
//! a reset.
//!
//! [`GoalEnv::phase_endpoints`]: eatc_core::GoalEnv::phase_endpoints

use crate::cell::{Cell, Pos, SIZE};
use crate::config::TaskKind;
use crate::env::GridEnv;
use crate::feasibility::feasible;
use crate::generate::{phase_targets, task_objects};
use crate::state::Status;
use eatc_core::{Perturbation, Space};
use std::sync::OnceLock;

/// Number of key-step objects whose cells are task parameters.
pub(crate) const fn task_object_count(kind: TaskKind) -> usize {
    match kind {
        TaskKind::Hunting | TaskKind::Salad => 3,
        TaskKind::Scavenging => 2,
    }
}

/// Length of the task-parameter vector of `kind`.
pub(crate) const fn task_param_dim(kind: TaskKind) -> usize {
    2 + 2 * task_object_count(kind)
}

/// The bounds of the task parameters of `kind`.
pub(crate) fn task_param_space(kind: TaskKind) -> &'static Space {
    static SPACES: OnceLock<[Space; 3]> = OnceLock::new();
    let spaces = SPACES.get_or_init(|| {
        TaskKind::ALL.map(|k| Space::uniform_box(task_param_dim(k), 1.0, (SIZE - 2) as f32))
    });
    &spaces[TaskKind::ALL
        .iter()
        .position(|k| *k == kind)
        .expect("TaskKind::ALL lists every kind")]
}

/// Whether `c` stays in place when the task's objects are re-placed.
const fn layout_or_animal(c: Cell) -> bool {
    matches!(
        c,
        Cell::Empty | Cell::Wall | Cell::Tree | Cell::Stone | Cell::Predator
    )
}

impl GridEnv {
    /// Write the current task parameters (see the module docs).
    pub(crate) fn write_task_params(&self, out: &mut [f32]) {
        let n = task_object_count(self.kind);
        assert_eq!(
            out.len(),
            2 + 2 * n,
            "task_params: out must have {} values",
            2 + 2 * n
        );
        let s = &self.state;
        out[0] = f32::from(s.start.x);
        out[1] = f32::from(s.start.y);
        for (o, t) in out[2..].chunks_exact_mut(2).zip(&s.targets[..n]) {
            o[0] = f32::from(t.x);
            o[1] = f32::from(t.y);
        }
    }

    /// Clip `p` into the bounds, round to cells, check the placement and, when
    /// valid, rebuild the episode with it (see the module docs).
    pub(crate) fn apply_task_params(&mut self, p: &[f32]) -> Perturbation {
        let n = task_object_count(self.kind);
        assert_eq!(
            p.len(),
            2 + 2 * n,
            "set_task_params: p must have {} values",
            2 + 2 * n
        );
        let mut v = p.to_vec();
        task_param_space(self.kind).clip(&mut v);
        let cell = |i: usize| Pos::new(v[2 * i].round() as u8, v[2 * i + 1].round() as u8);
        let agent = cell(0);
        let mut grid = self.state.grid;
        for c in grid.iter_mut() {
            if !layout_or_animal(*c) {
                *c = Cell::Empty;
            }
        }
        let objects = task_objects(self.kind);
        let mut placed = [agent; 3];
        let mut ok = grid[agent.index()] == Cell::Empty;
        for k in 0..n {
            let at = cell(k + 1);
            if !ok || at == agent || grid[at.index()] != Cell::Empty {
                ok = false;
                break;
            }
            grid[at.index()] = objects[k];
            placed[k] = at;
        }
        if self.kind == TaskKind::Scavenging {
            // the predator keeps its cell (the third placed object)
            match self.state.predator {
                Some(pr) => {
                    placed[2] = pr;
                    ok &= pr.manhattan(agent) >= self.config.predator_min_distance;
                }
                None => placed[2] = placed[1],
            }
        }
        if !ok || !feasible(&grid, agent, self.kind) {
            self.stats.reverted += 1;
            tracing::trace!(?v, env = %self.kind, "gridworld: infeasible task placement rejected");
            return Perturbation::RevertedInfeasible;
        }
        let s = &mut self.state;
        s.grid = grid;
        s.agent = agent;
        s.facing = crate::cell::Dir::North;
        s.inventory = Cell::Empty;
        s.phase = 0;
        s.visited = 1u128 << agent.index();
        s.status = Status::Running;
        s.start = agent;
        s.targets = phase_targets(self.kind, &grid, agent, placed);
        if self.kind == TaskKind::Hunting {
            s.deer = Some(placed[2]);
            s.deer_home = placed[2];
        }
        self.stats.accepted += 1;
        Perturbation::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GridConfig;
    use crate::state::OBS_DIM;
    use eatc_core::{rng_from_seed, Env, EnvParams, GoalEnv, Restore, Split, TaskRef};

    const T: TaskRef = TaskRef {
        split: Split::Train,
        env: 1,
        task: 0,
    };

    fn cfg() -> GridConfig {
        GridConfig {
            seed: 5,
            train_envs: 3,
            test_envs: 1,
            ..GridConfig::default()
        }
    }

    /// An env reset to `T` with every movable obstacle, wall segment and the
    /// predator moved out of the way, so that placements are predictable:
    /// the interior is empty but for the obstacles set along the row `y = 8`.
    fn env(kind: TaskKind) -> GridEnv {
        let mut env = GridEnv::new(kind, cfg()).expect("grid config");
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(T, &mut rng_from_seed(0), &mut obs);
        let s = &mut env.state;
        for i in 0..crate::cell::CELLS {
            let p = Pos::from_index(i);
            if p.interior() && s.grid[i] == Cell::Wall {
                s.grid[i] = Cell::Empty;
            }
        }
        // obstacles into the top row, left to right
        let n = s.n_obstacles as usize;
        let kinds: Vec<Cell> = s.obstacles[..n].iter().map(|p| s.grid[p.index()]).collect();
        for p in &s.obstacles[..n] {
            s.grid[p.index()] = Cell::Empty;
        }
        for (k, c) in kinds.into_iter().enumerate() {
            s.obstacles[k] = Pos::new(k as u8 + 1, 8);
            s.grid[s.obstacles[k].index()] = c;
        }
        if let Some(pr) = s.predator {
            s.grid[pr.index()] = Cell::Empty;
            s.predator = Some(Pos::new(8, 1));
            s.grid[Pos::new(8, 1).index()] = Cell::Predator;
        }
        // a fresh placement replaces whatever task objects the moves overwrote
        let p = base_params(kind);
        assert_eq!(env.set_task_params(&p), Perturbation::Accepted, "{kind}");
        env
    }

    fn base_params(kind: TaskKind) -> Vec<f32> {
        match kind {
            TaskKind::Scavenging => vec![1.0, 6.0, 3.0, 3.0, 5.0, 5.0],
            _ => vec![2.0, 2.0, 4.0, 2.0, 6.0, 2.0, 6.0, 5.0],
        }
    }

    fn obs(env: &GridEnv) -> Vec<f32> {
        let mut o = vec![0.0; OBS_DIM];
        env.observe(&mut o);
        o
    }

    #[test]
    fn task_params_set_the_phase_endpoints_observation_and_achieved_goal() {
        for kind in [TaskKind::Hunting, TaskKind::Salad] {
            let mut env = env(kind);
            let space = env.task_param_space().expect("exposed").clone();
            assert_eq!(space.flat_dim(), 8);
            let p = [3.0, 3.0, 3.0, 4.0, 7.0, 7.0, 5.0, 3.0];
            assert!(space.contains(&p));
            let before = obs(&env);
            assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
            let mut back = [0.0; 8];
            env.task_params(&mut back);
            assert_eq!(back, p);
            let (mut s, mut g) = ([0.0; 2], [0.0; 2]);
            let ends: Vec<([f32; 2], [f32; 2])> = (0..3)
                .map(|k| {
                    env.phase_endpoints(k, &mut s, &mut g);
                    (s, g)
                })
                .collect();
            assert_eq!(
                ends,
                [
                    ([3.0, 3.0], [3.0, 4.0]),
                    ([3.0, 4.0], [7.0, 7.0]),
                    ([7.0, 7.0], [5.0, 3.0])
                ],
                "{kind}"
            );
            let mut a = [0.0; 2];
            env.achieved_goal(&mut a);
            assert_eq!(a, [3.0, 3.0]);
            let objs = task_objects(kind);
            let st = env.state();
            assert_eq!(st.cell(Pos::new(3, 4)), objs[0]);
            assert_eq!(st.cell(Pos::new(7, 7)), objs[1]);
            assert_eq!(st.cell(Pos::new(5, 3)), objs[2]);
            // the old placement is gone
            assert_eq!(st.cell(Pos::new(4, 2)), Cell::Empty);
            let o = obs(&env);
            assert_ne!(o, before);
            // the object north of the agent shows in the view (row 1, column 2)
            let ch = objs[0] as usize - 1;
            assert_eq!(o[(crate::VIEW + 2) * crate::VIEW_CHANNELS + ch], 1.0);

            // the rebuilt task is solvable by the scripted solver's moves:
            // one step north faces the first object, picking it up is key step 1
            env.act(crate::Action::Move(crate::Dir::North));
            let r = env.act(crate::Action::PickUp);
            assert_eq!((r.reward, env.phase()), (1.0, 1), "{kind}");
        }
    }

    #[test]
    fn scavenging_foods_read_back_nearer_first_and_keep_the_predator() {
        let mut env = env(TaskKind::Scavenging);
        let pred = env.state().predator();
        let p = [1.0, 6.0, 7.0, 6.0, 1.0, 4.0];
        assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
        let mut back = [0.0; 6];
        env.task_params(&mut back);
        assert_eq!(back, [1.0, 6.0, 1.0, 4.0, 7.0, 6.0], "nearer food first");
        assert_eq!(env.state().predator(), pred);
        assert_eq!(env.state().cell(Pos::new(7, 6)), Cell::Food);
        assert_eq!(env.state().cell(Pos::new(1, 4)), Cell::Food);
        let (mut s, mut g) = ([0.0; 2], [0.0; 2]);
        env.phase_endpoints(1, &mut s, &mut g);
        assert_eq!((s, g), ([1.0, 4.0], [7.0, 6.0]));
        // the agent too near the predator at (8, 1)
        assert_eq!(
            env.set_task_params(&[7.0, 2.0, 3.0, 3.0, 5.0, 5.0]),
            Perturbation::RevertedInfeasible
        );
    }

    #[test]
    fn out_of_bounds_values_are_clipped_and_rounded() {
        let mut env = env(TaskKind::Hunting);
        let p = [-4.0, 2.2, 40.0, 1.6, 5.6, -1.0, f32::NAN, 5.0];
        assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
        let mut back = [0.0; 8];
        env.task_params(&mut back);
        // NaN clips to the middle of [1, 8], 4.5, which rounds away from 0
        assert_eq!(back, [1.0, 2.0, 8.0, 2.0, 6.0, 1.0, 5.0, 5.0]);
        assert!(env.task_param_space().is_some_and(|s| s.contains(&back)));
        assert_eq!(env.state().agent(), Pos::new(1, 2));
    }

    #[test]
    fn infeasible_placements_are_rejected_and_leave_the_state_identical() {
        let mut env = env(TaskKind::Salad);
        // a wall enclosing the cell (1, 1): (1, 2) and (2, 1)
        env.state.grid[Pos::new(1, 2).index()] = Cell::Wall;
        env.state.grid[Pos::new(2, 1).index()] = Cell::Wall;
        let before = env.save_state();
        let bytes = obs(&env);
        let stats = env.perturb_stats();
        let tree = env.state().obstacles()[0];
        let cases: [(&str, [f32; 8]); 6] = [
            ("agent on a wall", [1.0, 2.0, 4.0, 4.0, 6.0, 6.0, 6.0, 3.0]),
            (
                "object on a tree",
                [
                    4.0,
                    4.0,
                    f32::from(tree.x),
                    f32::from(tree.y),
                    6.0,
                    6.0,
                    6.0,
                    3.0,
                ],
            ),
            (
                "object on the agent",
                [4.0, 4.0, 4.0, 4.0, 6.0, 6.0, 6.0, 3.0],
            ),
            (
                "two objects on one cell",
                [4.0, 4.0, 5.0, 5.0, 5.0, 5.0, 6.0, 3.0],
            ),
            ("object cut off", [4.0, 4.0, 1.0, 1.0, 6.0, 6.0, 6.0, 3.0]),
            ("agent cut off", [1.0, 1.0, 4.0, 4.0, 6.0, 6.0, 6.0, 3.0]),
        ];
        for (what, p) in cases {
            assert_eq!(
                env.set_task_params(&p),
                Perturbation::RevertedInfeasible,
                "{what} must be rejected"
            );
            assert!(env.save_state() == before, "{what}: the state changed");
            assert_eq!(obs(&env), bytes, "{what}: the observation changed");
        }
        assert_eq!(env.perturb_stats().reverted, stats.reverted + 6);
        assert_eq!(env.perturb_stats().accepted, stats.accepted);
    }

    #[test]
    fn reset_restores_the_suites_task() {
        for kind in TaskKind::ALL {
            let mut env = GridEnv::new(kind, cfg()).expect("grid config");
            let mut o = vec![0.0; OBS_DIM];
            env.reset(T, &mut rng_from_seed(3), &mut o);
            let suite = env.save_state();
            let mut orig = vec![0.0; task_param_dim(kind)];
            env.task_params(&mut orig);
            // some accepted placement: try the interior cells for the agent
            let mut accepted = false;
            for i in 0..64u8 {
                let mut p = orig.clone();
                p[0] = f32::from(1 + i % 8);
                p[1] = f32::from(1 + i / 8);
                if p != orig && env.set_task_params(&p) == Perturbation::Accepted {
                    accepted = true;
                    break;
                }
            }
            assert!(accepted, "{kind}: no other start cell accepted");
            assert!(env.save_state() != suite);
            env.reset(T, &mut rng_from_seed(3), &mut o);
            assert!(env.save_state() == suite, "{kind}: reset restores the task");
            let mut back = vec![0.0; task_param_dim(kind)];
            env.task_params(&mut back);
            assert_eq!(back, orig);
        }
    }
}
