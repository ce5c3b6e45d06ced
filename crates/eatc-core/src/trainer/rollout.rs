//! Running the agent on one sub-task: the one rollout routine shared by the
//! EAT-C trainer and every baseline (so all methods store transitions, count
//! steps, pay rewards and decide "reached" the same way).
//!
//! Reward rules (docs/DECISIONS.md, "Rewards the agent learns from"):
//! - reaching an interior sub-goal ([`GoalEnv::subgoal_reached`]) or a phase
//!   target (the environment advances its phase) pays the layer's sub-goal
//!   reward [`GoalEnv::subgoal_reward`] (of layer 0 for every layer with
//!   [`super::SubgoalReward::Constant`]) on top of the environment's reward;
//! - on the step that solves the task the environment already pays its
//!   success reward ([`GoalEnv::success_reward`]), so the trainer adds only
//!   what the sub-goal reward exceeds it by: the final success is paid once;
//! - every stored reward is multiplied by [`Storage::reward_scale`], so the
//!   critics see values of order 1 whatever the environment's units.
//!
//! Bootstrapping: reaching an interior sub-goal ends its sub-task (a true
//! terminal for the learner, as in goal-conditioned RL), unless the caller
//! names the goal pursued after it ([`Subtask::next_subgoal`],
//! [`super::TrainerConfig::chain_subgoals`]): then the transition bootstraps
//! from the next input built with that goal. Advancing the phase
//! (a key step, whether it is the sub-task's target or is passed on the way to
//! an interior sub-goal) ends nothing: when the caller names the goal the
//! agent pursues next ([`Subtask::next_goal`]), the transition bootstraps from
//! the next input built with that goal, so value flows back from later phases
//! into how a key step is approached (the pusher's object is approached from
//! the side it must be pushed from).

use super::{GoalSlots, InputLayout};
use crate::{ActMode, Agent, GoalEnv, Rng, Transition};
use rand::Rng as _;

/// How learning rollouts store their transitions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Storage {
    /// Factor on every stored reward (environment reward plus sub-goal
    /// reward). See [`super::TrainerConfig::reward_scale`].
    pub reward_scale: f32,
    /// Hindsight relabels per transition ("future" strategy of Andrychowicz
    /// et al. 2017): each transition is also stored with this many goals
    /// achieved later in the same sub-task. 0 = off. See
    /// [`super::TrainerConfig::hindsight`].
    pub hindsight: usize,
    /// Which layer's sub-goal reward a reached sub-goal pays. See
    /// [`super::TrainerConfig::subgoal_reward`].
    pub subgoal_reward: super::SubgoalReward,
}

impl Default for Storage {
    fn default() -> Self {
        Storage {
            reward_scale: 1.0,
            hindsight: 0,
            subgoal_reward: super::SubgoalReward::Constant,
        }
    }
}

/// One sub-task to run.
#[derive(Debug, Clone, Copy)]
pub struct Subtask<'a> {
    /// The sub-goal (or phase target) in the goal space.
    pub goal: &'a [f32],
    /// `goal` is the current phase's target: reached when the environment
    /// advances its phase (a key step may need an action), not by distance.
    /// The agent's goal then follows the target if it moves
    /// ([`crate::GoalEnv::track_target`]).
    pub target: bool,
    /// The goal the agent pursues once this sub-task's phase advances (its
    /// target reached, or the key step passed on the way to an interior
    /// sub-goal), if the task goes on; learning transitions bootstrap across
    /// the key step with it. Without it, a step that advances the phase
    /// during an interior sub-goal bootstraps from a (state, goal) pair no
    /// sub-task ever continues from, which only the critic's extrapolation
    /// prices.
    pub next_goal: Option<NextGoal<'a>>,
    /// For an interior sub-goal: the goal pursued once it is reached, the
    /// layer's next sub-goal of the same phase or its target
    /// ([`super::TrainerConfig::chain_subgoals`]). With it the transition
    /// that reaches the sub-goal bootstraps from the next input built with
    /// that goal instead of ending as a true terminal; `None`: a reached
    /// interior sub-goal is a terminal.
    pub next_subgoal: Option<NextGoal<'a>>,
    /// Step budget.
    pub budget: usize,
    /// Tree layer k (sets the sub-goal reward: 150/2^k, or 150 with
    /// [`super::SubgoalReward::Constant`]).
    pub layer: usize,
    /// `Some`: explore and store transitions this way; `None`: deterministic
    /// actions (unless `sample`), nothing stored (evaluation).
    pub learn: Option<Storage>,
    /// With `learn: None`, sample the agent's actions ([`ActMode::Explore`])
    /// instead of taking its deterministic ones ([`super::TestActions::Sample`]).
    pub sample: bool,
    /// Tell the environment that `goal` is what the agent pursues
    /// ([`crate::GoalEnv::pursue`]), so that its shaping measures progress
    /// toward an interior sub-goal; with `false` (or for a phase target) the
    /// environment is told to pursue its phase's target.
    pub pursue: bool,
    /// Where the agent's input carries `goal` ([`super::TrainerConfig::goal_slots`]);
    /// the agent must have been built for the same layout.
    pub goal_slots: GoalSlots,
    /// The input carries the target flag ([`super::TrainerConfig::target_flag`]).
    pub target_flag: bool,
}

/// The goal pursued after a key step ([`Subtask::next_goal`]).
#[derive(Debug, Clone, Copy)]
pub struct NextGoal<'a> {
    /// The goal, in the goal space.
    pub goal: &'a [f32],
    /// It is the next phase's target (else an interior sub-goal, which the
    /// environment is told of with [`crate::GoalEnv::pursue`] when the
    /// sub-task pursues its own goal, so that the input bootstrapped into is
    /// the one the next sub-task starts from).
    pub target: bool,
}

/// Result of one sub-task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubtaskResult {
    /// Environment steps taken.
    pub steps: usize,
    /// Whether the sub-goal was reached (for a phase target: the phase advanced).
    pub reached: bool,
    /// The environment ended the episode (terminal or horizon).
    pub env_ended: bool,
    /// The environment ended it with a true terminal (solved, caught,
    /// collision), not at the horizon.
    pub terminated: bool,
    /// The whole task was solved.
    pub solved: bool,
    /// Sum of the environment's rewards (sub-goal rewards not included, not
    /// scaled).
    pub reward: f32,
    /// The episode ended in a collision (arm).
    pub collided: bool,
}

/// What hindsight relabelling needs of one stored step.
struct Step {
    action: Vec<f32>,
    env_reward: f32,
    env_terminated: bool,
    truncated: bool,
}

/// Run `agent` toward `task.goal` for up to `task.budget` steps from the
/// environment's current state (see [`Subtask`] and the module docs for the
/// reward and bootstrapping rules). Learning transitions are handed to
/// `agent.observe` and then to `sink`; hindsight relabels go to the agent only.
pub fn run_subtask<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &mut E,
    agent: &mut A,
    rng: &mut Rng,
    task: &Subtask<'_>,
    sink: &mut dyn FnMut(&Transition<'_>),
) -> SubtaskResult {
    run_subtask_observed(env, agent, rng, task, sink, &mut |_, _, _| {})
}

/// [`run_subtask`] that also shows the environment to `on_step` after every
/// step, with the environment reward of the sub-task so far and the goal
/// the agent pursues next (a phase target tracked as
/// [`crate::GoalEnv::track_target`] moves it, kept where it was last
/// tracked once the phase advances) — for recording an episode; it must
/// not change the environment.
pub fn run_subtask_observed<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &mut E,
    agent: &mut A,
    rng: &mut Rng,
    task: &Subtask<'_>,
    sink: &mut dyn FnMut(&Transition<'_>),
    on_step: &mut dyn FnMut(&E, f32, &[f32]),
) -> SubtaskResult {
    let spec = env.spec();
    let (od, gd, ad) = (
        spec.observation.flat_dim(),
        spec.goal.flat_dim(),
        spec.action.flat_dim(),
    );
    // a phase target follows its key object if that moves
    // (`GoalEnv::track_target`); `input_goal` is the goal of the input the
    // agent acts on, `goal` the one after the step
    let mut goal = task.goal.to_vec();
    let mut input_goal = goal.clone();
    if task.target {
        env.track_target(&mut goal);
    }
    let layout = InputLayout::of(&*env, task.goal_slots, task.target_flag);
    let id = layout.dim();
    let mut obs = vec![0.0; od];
    let mut achieved = vec![0.0; gd];
    let mut input = vec![0.0; id];
    let mut next_input = vec![0.0; id];
    let mut action = vec![0.0; ad];
    let mode = if task.learn.is_some() || task.sample {
        ActMode::Explore
    } else {
        ActMode::Deterministic
    };
    let hindsight = task.learn.map_or(0, |s| s.hindsight);
    // hindsight needs the raw observations and achieved goals of every step,
    // and whether the environment would accept a goal there at all
    // (`subgoal_reached(a, a)`: the gridworld also asks for the phase's object)
    let (mut obs_log, mut ach_log, mut steps_log) = (Vec::new(), Vec::new(), Vec::new());
    let mut ok_log = Vec::new();
    // the environment's shaping (and, where it shows one, its observation of
    // the goal) follows this sub-task's goal from the first input on
    env.pursue((task.pursue && !task.target).then_some(&goal));
    env.observe(&mut obs);
    env.achieved_goal(&mut achieved);
    if hindsight > 0 {
        obs_log.extend_from_slice(&obs);
        ach_log.extend_from_slice(&achieved);
        ok_log.push(env.subgoal_reached(&achieved, &achieved));
    }
    let start_phase = env.phase();
    layout.write(&obs, &goal, &achieved, start_phase, task.target, &mut input);
    let mut reward_sum = 0.0;
    let mut result = SubtaskResult {
        steps: task.budget,
        reached: false,
        env_ended: false,
        terminated: false,
        solved: false,
        reward: 0.0,
        collided: false,
    };
    for step in 1..=task.budget {
        agent.act(&input, mode, rng, &mut action);
        let out = env.step(&action, rng, &mut obs);
        env.achieved_goal(&mut achieved);
        let advanced = env.phase() > start_phase;
        let reached_goal = if task.target {
            advanced
        } else {
            !advanced && env.subgoal_reached(&achieved, &goal)
        };
        input_goal.copy_from_slice(&goal);
        if task.target && !advanced {
            env.track_target(&mut goal);
        }
        reward_sum += out.reward;
        on_step(&*env, reward_sum, &goal);
        if let Some(store) = task.learn {
            let paid = env.subgoal_reward(store.subgoal_reward.paid_layer(task.layer));
            let bonus = match (reached_goal, out.success) {
                (false, _) => 0.0,
                (true, false) => paid,
                (true, true) => (paid - env.success_reward()).max(0.0),
            };
            // a phase that advances with the task still going on (a reached
            // key step, or one passed on the way to an interior sub-goal)
            // bootstraps into the next goal; a reached interior sub-goal ends
            // its sub-task, as a terminal unless it is chained into the next
            // goal of its phase
            let across = match (task.next_goal, task.next_subgoal) {
                (Some(next), _) if advanced && !out.terminated => Some(next),
                (_, Some(next)) if reached_goal && !out.terminated => Some(next),
                _ => None,
            };
            match across {
                Some(next) => {
                    // observed as the next sub-task will start: told its goal
                    // (a phase target of the same phase is pursued as `None`;
                    // after a key step the environment has cleared it itself)
                    if task.pursue && (!next.target || !advanced) {
                        env.pursue((!next.target).then_some(next.goal));
                        env.observe(&mut obs);
                    }
                    let p = env.phase();
                    layout.write(&obs, next.goal, &achieved, p, next.target, &mut next_input)
                }
                None => {
                    let p = start_phase;
                    layout.write(&obs, &goal, &achieved, p, task.target, &mut next_input)
                }
            }
            let terminated = out.terminated || (reached_goal && across.is_none());
            let truncated =
                !terminated && (out.truncated || step == task.budget || advanced || reached_goal);
            let t = Transition {
                obs: &input,
                action: &action,
                reward: (out.reward + bonus) * store.reward_scale,
                next_obs: &next_input,
                terminated,
                truncated,
                goal: &input_goal,
            };
            agent.observe(&t);
            sink(&t);
            std::mem::swap(&mut input, &mut next_input);
            if hindsight > 0 && !advanced {
                // a step that changed the phase measures its achieved goal in
                // the next phase's terms: it is neither relabelled nor a goal
                obs_log.extend_from_slice(&obs);
                ach_log.extend_from_slice(&achieved);
                ok_log.push(env.subgoal_reached(&achieved, &achieved));
                steps_log.push(Step {
                    action: action.clone(),
                    env_reward: out.reward,
                    env_terminated: out.terminated,
                    truncated,
                });
            }
        } else {
            layout.write(&obs, &goal, &achieved, start_phase, task.target, &mut input);
        }
        if out.terminated || out.truncated || reached_goal || advanced {
            result = SubtaskResult {
                steps: step,
                reached: reached_goal || advanced,
                env_ended: out.terminated || out.truncated,
                terminated: out.terminated,
                solved: out.success,
                reward: 0.0,
                collided: env.collided(),
            };
            break;
        }
    }
    result.reward = reward_sum;
    if let (Some(store), true) = (task.learn, hindsight > 0 && !steps_log.is_empty()) {
        let log = Log {
            layout,
            phase: start_phase,
            od,
            gd,
            obs: &obs_log,
            achieved: &ach_log,
            accepts: &ok_log,
            steps: &steps_log,
        };
        relabel(env, agent, rng, task.layer, store, &log);
    }
    result
}

/// The rows hindsight relabelling reads: row 0 is the sub-task's start,
/// row i + 1 the state after logged step i.
struct Log<'a> {
    /// The agent's input layout and the phase of the sub-task's goals.
    layout: InputLayout,
    phase: usize,
    /// Observation and goal widths.
    od: usize,
    gd: usize,
    obs: &'a [f32],
    achieved: &'a [f32],
    /// Whether the environment accepted a goal at the row's state at all
    /// (`subgoal_reached(a, a)`): a relabelled goal counts as reached only
    /// where a real sub-goal would, so relabels never contradict the real
    /// reward rule (in the gridworld, a cell walked to after dropping the
    /// phase's object pays nothing either way).
    accepts: &'a [bool],
    steps: &'a [Step],
}

/// Store every logged step again with `store.hindsight` goals achieved at
/// the same or a later step of the sub-task.
fn relabel<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &E,
    agent: &mut A,
    rng: &mut Rng,
    layer: usize,
    store: Storage,
    log: &Log<'_>,
) {
    let (od, gd) = (log.od, log.gd);
    let (obs_log, ach_log, steps) = (log.obs, log.achieved, log.steps);
    let id = log.layout.dim();
    let (mut input, mut next_input) = (vec![0.0; id], vec![0.0; id]);
    let n = steps.len();
    let row = |dim: usize, i: usize| i * dim..(i + 1) * dim;
    for (t, s) in steps.iter().enumerate() {
        for _ in 0..store.hindsight {
            // achieved goals after steps t..n-1 live in rows t+1..=n
            let future = rng.random_range(t + 1..=n);
            let g = &ach_log[row(gd, future)];
            let a0 = &ach_log[row(gd, t)];
            let a1 = &ach_log[row(gd, t + 1)];
            let p = log.phase;
            // a hindsight goal is reached by distance, as an interior sub-goal
            log.layout
                .write(&obs_log[row(od, t)], g, a0, p, false, &mut input);
            log.layout
                .write(&obs_log[row(od, t + 1)], g, a1, p, false, &mut next_input);
            let reached =
                log.accepts[t + 1] && env.goal_distance(a1, g) <= env.spec().goal_tolerance;
            let bonus = if reached {
                env.subgoal_reward(store.subgoal_reward.paid_layer(layer))
            } else {
                0.0
            };
            let terminated = s.env_terminated || reached;
            agent.observe(&Transition {
                obs: &input,
                action: &s.action,
                reward: (s.env_reward + bonus) * store.reward_scale,
                next_obs: &next_input,
                terminated,
                truncated: !terminated && s.truncated,
                goal: g,
            });
        }
    }
}

/// One flat (single-layer) episode from the environment's current state,
/// the way the `sac` method trains and every method is tested: for each phase
/// in turn the agent aims at the phase target. Training (`learn = Some`)
/// gives each phase the layer-0 sub-task budget ([`super::subtask_budget`])
/// and bootstraps across key steps into the next phase's target; evaluating
/// (`learn = None`) keeps pursuing the current phase's target until the
/// environment advances it or the horizon ends — the test protocol never
/// sends the agent ahead of the environment. The agent's input has one goal
/// slot ([`GoalSlots::Shared`]). The caller resets the environment first.
pub fn flat_episode<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &mut E,
    agent: &mut A,
    rng: &mut Rng,
    learn: Option<Storage>,
    sink: &mut dyn FnMut(&Transition<'_>),
) -> super::EvalEpisode {
    let gd = env.spec().goal.flat_dim();
    let horizon = env.spec().horizon;
    let (mut start, mut target, mut next) = (vec![0.0; gd], vec![0.0; gd], vec![0.0; gd]);
    let budget = match learn {
        Some(_) => super::subtask_budget(env, 0),
        None => horizon,
    };
    let phases = env.phases();
    let mut out = super::EvalEpisode::default();
    for p in 0..phases {
        if env.phase() > p {
            continue;
        }
        env.phase_endpoints(p, &mut start, &mut target);
        let has_next = p + 1 < phases;
        if has_next {
            env.phase_endpoints(p + 1, &mut start, &mut next);
            env.phase_endpoints(p, &mut start, &mut target);
        }
        let task = Subtask {
            sample: false,
            goal: &target,
            target: true,
            next_goal: has_next.then_some(NextGoal {
                goal: next.as_slice(),
                target: true,
            }),
            next_subgoal: None,
            budget,
            layer: 0,
            learn,
            pursue: false,
            goal_slots: GoalSlots::Shared,
            target_flag: false,
        };
        let r = run_subtask(env, agent, rng, &task, sink);
        out.ret += r.reward;
        out.steps += r.steps;
        out.collided |= r.collided;
        if r.solved {
            out.success = true;
            break;
        }
        if r.env_ended || !r.reached {
            break;
        }
    }
    out.with_progress_of(env)
}
