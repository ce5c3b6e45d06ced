//! The hunting deer moves, so the last phase's target is where the deer is,
//! not where it stood at reset: the agent's goal follows it
//! (`GoalEnv::track_target`), and an agent that walks to its goal and acts
//! on it hunts the deer.

use eatc_core::trainer::{run_subtask_observed, Subtask};
use eatc_core::{ActMode, Agent, Env, GoalEnv, Rng, Split, Stats, TaskRef, TrainError, Transition};
use eatc_gridworld::{
    solver, Action, Cell, Dir, GridConfig, GridEnv, Pos, TaskKind, INVENTORY_LEN, OBS_DIM, VIEW,
    VIEW_CHANNELS, VIEW_LEN,
};

/// Acts on its input alone, the way a learned policy must: the
/// goal-minus-achieved vector after the observation and goal, the 5×5 view
/// and the facing one-hot inside the observation. Next to the goal it faces it and places;
/// otherwise it steps along the larger coordinate gap (the other one when
/// the view shows that cell occupied).
struct GoalFollower;

fn toward(dx: f32, dy: f32) -> [Option<Dir>; 2] {
    let h = (dx != 0.0).then_some(if dx > 0.0 { Dir::East } else { Dir::West });
    let v = (dy != 0.0).then_some(if dy > 0.0 { Dir::North } else { Dir::South });
    if dx.abs() >= dy.abs() {
        [h, v]
    } else {
        [v, h]
    }
}

impl Agent for GoalFollower {
    fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        // input = observation ⊕ goal ⊕ (goal − achieved)
        let (obs, diff) = (&input[..OBS_DIM], &input[OBS_DIM + 2..]);
        let facing = &obs[VIEW_LEN + INVENTORY_LEN..VIEW_LEN + INVENTORY_LEN + 4];
        let (dx, dy) = (diff[0], diff[1]);
        let act = if dx.abs() + dy.abs() == 1.0 {
            let d = toward(dx, dy)[0].unwrap();
            // the facing one-hot is indexed by the discriminant, as the
            // observation writes it
            if facing[d as usize] == 1.0 {
                Action::Place
            } else {
                Action::Move(d)
            }
        } else {
            // the view cell one step in direction d: row 0 is north
            let free = |d: Dir| {
                let (r, c) = match d {
                    Dir::West => (2, 1),
                    Dir::East => (2, 3),
                    Dir::North => (1, 2),
                    Dir::South => (3, 2),
                };
                let cell = (r * VIEW + c) * VIEW_CHANNELS;
                obs[cell..cell + VIEW_CHANNELS].iter().all(|&v| v == 0.0)
            };
            let dirs = toward(dx, dy);
            dirs.into_iter()
                .flatten()
                .find(|d| free(*d))
                .or(dirs[0])
                .map_or(Action::PickUp, Action::Move)
        };
        a[0] = act.index() as f32;
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// Hunting, training environment `e`, played by the scripted solver until
/// the axe is in hand (the last phase: take it to the deer). `None` if the
/// episode ends first.
fn carrying_the_axe(e: usize, seed: u64) -> Option<(GridEnv, Rng)> {
    let mut env = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
    let mut rng = eatc_core::rng_from_seed(seed);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let task = TaskRef {
        split: Split::Train,
        env: e,
        task: 0,
    };
    env.reset(task, &mut rng, &mut obs);
    while env.phase() < 2 || env.state().inventory() != Cell::Axe {
        let out = env.act(solver::next_action(&env));
        if out.terminated || out.truncated {
            return None;
        }
    }
    Some((env, rng))
}

fn cell(p: Pos) -> [f32; 2] {
    [p.x as f32, p.y as f32]
}

/// Run the agent on the last phase's target, as the trainer and the test
/// protocol do; returns whether the deer was hunted, and the deer's cell
/// before the sub-task and after each step.
fn hunt(
    env: &mut GridEnv,
    rng: &mut Rng,
    agent: &mut dyn Agent,
    budget: usize,
) -> (bool, Vec<[f32; 2]>) {
    let (mut start, mut target) = ([0.0; 2], [0.0; 2]);
    env.phase_endpoints(2, &mut start, &mut target);
    let mut deer = vec![cell(env.state().deer().unwrap())];
    let r = run_subtask_observed(
        env,
        agent,
        rng,
        &Subtask {
            sample: false,
            goal: &target,
            target: true,
            next_goal: None,
            next_subgoal: None,
            budget,
            layer: 0,
            learn: None,
            pursue: false,
            goal_slots: eatc_core::trainer::GoalSlots::Shared,
            target_flag: false,
        },
        &mut |_| {},
        &mut |env, _, _| {
            if let Some(d) = env.state().deer() {
                deer.push(cell(d));
            }
        },
    );
    (r.solved, deer)
}

#[test]
fn the_agent_s_goal_follows_the_deer() {
    // the agent waits (pick up with full hands does nothing) while the deer
    // wanders: every input names the deer's cell of that moment
    let mut moved = 0;
    for e in 0..20 {
        let Some((mut env, mut rng)) = carrying_the_axe(e, 11) else {
            continue;
        };
        let start = env.state().targets()[2];
        let (mut s, mut target) = ([0.0; 2], [0.0; 2]);
        env.phase_endpoints(2, &mut s, &mut target);
        assert_eq!(
            target,
            cell(start),
            "phase_endpoints keeps the deer's start cell"
        );
        let mut waiter = Waiter::default();
        let (_, deer) = hunt(&mut env, &mut rng, &mut waiter, 30);
        assert_eq!(waiter.goals.len(), 30);
        for (i, g) in waiter.goals.iter().enumerate() {
            assert_eq!(
                *g, deer[i],
                "env {e}, step {i}: the goal is the deer's cell"
            );
        }
        moved += usize::from(deer.iter().any(|d| *d != cell(start)));
    }
    assert!(
        moved >= 10,
        "the deer left its start cell in {moved} of 20 environments"
    );
}

/// Does nothing (pick up with the axe in hand) and records its goals.
#[derive(Default)]
struct Waiter {
    goals: Vec<[f32; 2]>,
}

impl Agent for Waiter {
    fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        self.goals.push([input[OBS_DIM], input[OBS_DIM + 1]]);
        a[0] = Action::PickUp.index() as f32;
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

#[test]
fn an_agent_that_walks_to_its_goal_hunts_the_moving_deer() {
    // after a delay that lets the deer wander, the follower is sent to the
    // phase target: it hunts the deer where it stands (52 of 60 here), where
    // a goal fixed at the deer's start cell led it onto that empty cell, to
    // drop the axe there (10 of 60)
    let (mut tries, mut hunted) = (0, 0);
    for e in 0..60 {
        let Some((mut env, mut rng)) = carrying_the_axe(e, 5) else {
            continue;
        };
        // wander first: the deer moves while the agent waits (pick up with
        // the axe in hand does nothing)
        for _ in 0..15 {
            env.act(Action::PickUp);
        }
        let mut agent = GoalFollower;
        let (solved, _) = hunt(&mut env, &mut rng, &mut agent, 60);
        tries += 1;
        hunted += usize::from(solved);
    }
    assert!(tries >= 50, "{tries}");
    let rate = hunted as f64 / tries as f64;
    assert!(
        rate >= 0.8,
        "the follower hunted the deer in {hunted} of {tries}"
    );
}

/// [`GoalFollower`], acting on its goal by turns: picking up, then placing.
#[derive(Default)]
struct Crafter {
    turn: bool,
}

impl Agent for Crafter {
    fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, a: &mut [f32]) {
        GoalFollower.act(input, mode, rng, a);
        if a[0] == Action::Place.index() as f32 {
            self.turn = !self.turn;
            if self.turn {
                a[0] = Action::PickUp.index() as f32;
            }
        }
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

#[test]
fn a_recorded_test_episode_shows_the_deer_s_cell_as_the_hunt_s_goal() {
    // the frames of the test protocol (`eatc render`) name the goal the
    // agent pursues: in the hunt, the deer's cell of that frame, not the
    // cell it started on
    use eatc_core::testing::{CountingGenerator, MidpointPlanner};
    use eatc_core::trainer::{Trainer, TrainerConfig};
    let env = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
    let suite = env.spec().suite;
    let mut tr = Trainer::new(
        env,
        Crafter::default(),
        MidpointPlanner::default(),
        CountingGenerator::default(),
        TrainerConfig::default(),
        3,
    );
    let (mut hunt_frames, mut moved) = (0, 0);
    for i in 0..20 {
        let task = suite.task(Split::HeldOutEnv, i);
        let mut start = None;
        tr.eval_task_recorded(task, i as u64, &mut |env, s| {
            if !(s.target && s.phase == 2 && env.phase() == 2) {
                return;
            }
            let Some(deer) = env.state().deer() else {
                return;
            };
            assert_eq!(s.goal, cell(deer), "task {i}, step {}", s.step);
            let first = *start.get_or_insert(deer);
            hunt_frames += 1;
            moved += usize::from(deer != first);
        })
        .unwrap();
    }
    assert!(
        hunt_frames >= 50 && moved >= 20,
        "{hunt_frames} frames of the hunt, {moved} with the deer off its first cell"
    );
}
