//! Sub-goals respect what the agent carries, and the environment generator
//! never makes a pending sub-goal unreachable.

use eatc_core::trainer::{run_subtask, Storage, Subtask};
use eatc_core::{
    ActMode, Agent, Env, GoalEnv, Perturbable, Perturbation, Rng, Split, Stats, TaskRef,
    TrainError, Transition,
};
use eatc_gridworld::{solver, Action, Cell, Dir, GridConfig, GridEnv, TaskKind};

/// Replays a fixed list of actions (then stands still by placing nothing).
struct Replay {
    actions: Vec<Action>,
    next: usize,
    rewards: Vec<f32>,
}

impl Agent for Replay {
    fn act(&mut self, _: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        let act = self
            .actions
            .get(self.next)
            .copied()
            .unwrap_or(Action::Place);
        self.next += 1;
        a[0] = act.index() as f32;
    }
    fn observe(&mut self, t: &Transition<'_>) {
        self.rewards.push(t.reward);
    }
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// Salad, training environment 0, played by the scripted solver until the
/// lettuce is in hand (phase 1: carry it to the tomato).
fn carrying_lettuce() -> (GridEnv, Rng) {
    let mut env = GridEnv::new(TaskKind::Salad, GridConfig::default()).unwrap();
    let mut rng = eatc_core::rng_from_seed(7);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let task = TaskRef {
        split: Split::Train,
        env: 0,
        task: 0,
    };
    env.reset(task, &mut rng, &mut obs);
    while env.phase() == 0 {
        let a = solver::next_action(&env);
        env.act(a);
    }
    assert_eq!(env.state().inventory(), Cell::Lettuce);
    (env, rng)
}

/// An empty neighbour of the agent other than the faced cell, and the
/// direction to it.
fn side_step(env: &GridEnv) -> (Dir, [f32; 2]) {
    let s = env.state();
    for d in Dir::ALL {
        let Some(p) = s.agent().step(d) else { continue };
        if p != s.faced() && env.walkable(p) {
            return (d, [p.x as f32, p.y as f32]);
        }
    }
    panic!("the agent is boxed in");
}

fn run(env: &mut GridEnv, rng: &mut Rng, actions: Vec<Action>, goal: &[f32]) -> (bool, Vec<f32>) {
    run_with(env, rng, actions, goal, 0)
}

/// [`run`] with `hindsight` relabels per stored step (rewards of both kinds).
fn run_with(
    env: &mut GridEnv,
    rng: &mut Rng,
    actions: Vec<Action>,
    goal: &[f32],
    hindsight: usize,
) -> (bool, Vec<f32>) {
    let mut agent = Replay {
        actions,
        next: 0,
        rewards: Vec::new(),
    };
    let r = run_subtask(
        env,
        &mut agent,
        rng,
        &Subtask {
            sample: false,
            goal,
            target: false,
            next_goal: None,
            next_subgoal: None,
            budget: 4,
            layer: 2,
            learn: Some(Storage {
                hindsight,
                ..Storage::default()
            }),
            pursue: true,
            goal_slots: eatc_core::trainer::GoalSlots::Shared,
            target_flag: false,
        },
        &mut |_| {},
    );
    (r.reached, agent.rewards)
}

#[test]
fn a_subgoal_walked_to_without_the_phase_object_pays_nothing() {
    // carrying the lettuce: one step to the sub-goal cell reaches it
    let (mut env, mut rng) = carrying_lettuce();
    let (dir, goal) = side_step(&env);
    let (reached, rewards) = run(&mut env, &mut rng, vec![Action::Move(dir)], &goal);
    assert!(reached);
    assert!(
        rewards.iter().any(|&r| r >= env.subgoal_reward(2)),
        "{rewards:?}"
    );

    // dropping the lettuce on the floor first: standing on the cell is not enough
    let (mut env, mut rng) = carrying_lettuce();
    let (dir, goal) = side_step(&env);
    let (reached, rewards) = run(
        &mut env,
        &mut rng,
        vec![Action::Place, Action::Move(dir)],
        &goal,
    );
    assert_eq!(
        env.state().inventory(),
        Cell::Empty,
        "the lettuce was dropped"
    );
    let mut at = [0.0; 2];
    env.achieved_goal(&mut at);
    assert_eq!(at, goal, "the agent stands on the sub-goal cell");
    assert!(!reached);
    assert!(
        rewards.iter().all(|&r| r < 1.0),
        "no sub-goal reward: {rewards:?}"
    );
    assert!(!env.subgoal_reached(&at, &goal));
}

#[test]
fn hindsight_relabels_follow_the_same_rule() {
    // relabelled with the cells the agent walked to, a step carrying the
    // lettuce is a reached sub-goal ...
    let (mut env, mut rng) = carrying_lettuce();
    let (dir, goal) = side_step(&env);
    let (_, rewards) = run_with(&mut env, &mut rng, vec![Action::Move(dir)], &goal, 4);
    assert_eq!(rewards.len(), 1 + 4, "one step, four relabels");
    assert!(rewards[1..].iter().all(|&r| r >= env.subgoal_reward(2)));

    // ... but after dropping it, no relabelled goal pays either: the real
    // rule and the relabelled one never disagree on the same input
    let (mut env, mut rng) = carrying_lettuce();
    let (dir, goal) = side_step(&env);
    let actions = vec![
        Action::Place,
        Action::Move(dir),
        Action::Place,
        Action::Place,
    ];
    let (_, rewards) = run_with(&mut env, &mut rng, actions, &goal, 4);
    assert_eq!(rewards.len(), 4 * (1 + 4), "four steps, four relabels each");
    assert!(rewards.iter().all(|&r| r < 1.0), "{rewards:?}");
}

#[test]
fn the_generator_cannot_wall_off_a_pending_subgoal() {
    // every EG action on many states: an accepted proposal leaves each
    // protected cell reachable; one that would not is reverted as protected
    let mut env = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
    let mut rng = eatc_core::rng_from_seed(3);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut protected_seen = 0;
    for e in 0..40 {
        let task = TaskRef {
            split: Split::Train,
            env: e,
            task: 0,
        };
        for code in 0..eatc_gridworld::EG_ACTIONS {
            env.reset(task, &mut rng, &mut obs);
            let a = env.state().agent();
            // protect every empty cell within distance 2 of the agent
            let mut keep = Vec::new();
            for p in (0..eatc_gridworld::CELLS).map(eatc_gridworld::Pos::from_index) {
                if env.walkable(p) && p.manhattan(a) <= 2 && p != a {
                    keep.extend_from_slice(&[p.x as f32, p.y as f32]);
                }
            }
            let before = env.state().clone();
            match env.perturb_protecting(&[code as f32], &keep) {
                Perturbation::Accepted => {
                    for g in keep.chunks(2) {
                        let p = eatc_gridworld::Pos::new(g[0] as u8, g[1] as u8);
                        assert!(env.walkable(p), "env {e} code {code}: {p:?} covered");
                    }
                }
                Perturbation::RevertedProtected => {
                    protected_seen += 1;
                    assert_eq!(env.state(), &before, "a refused proposal is undone");
                }
                Perturbation::RevertedInfeasible => assert_eq!(env.state(), &before),
            }
        }
    }
    assert!(protected_seen > 0, "some proposals must have been refused");
    assert_eq!(env.perturb_stats().protected, protected_seen);
}
