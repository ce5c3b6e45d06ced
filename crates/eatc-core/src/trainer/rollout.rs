//! Running the agent on one sub-task: the one rollout routine shared by the
//! EAT-C trainer and every baseline (so all methods store transitions, count
//! steps and decide "reached" the same way).

use super::agent_input;
use crate::{ActMode, Agent, GoalEnv, Rng, Transition};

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
    /// Sum of the environment's rewards (sub-goal rewards not included).
    pub reward: f32,
    /// The episode ended in a collision (arm).
    pub collided: bool,
}

/// Run `agent` toward `goal` for up to `budget` steps from the environment's
/// current state. A phase target (`target = true`) is reached when the
/// environment advances its phase; an interior sub-goal when the achieved goal
/// is within the goal tolerance.
///
/// With `learn = true` actions explore and every transition (with the layer-`layer`
/// sub-goal reward added on reaching the goal, terminal and truncation kept
/// apart) is handed to `agent.observe` and then to `sink`; with `learn = false`
/// actions are deterministic and nothing is stored.
pub fn run_subtask<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &mut E,
    agent: &mut A,
    rng: &mut Rng,
    goal: &[f32],
    target: bool,
    budget: usize,
    layer: usize,
    learn: bool,
    sink: &mut dyn FnMut(&Transition<'_>),
) -> SubtaskResult {
    let spec = env.spec();
    let (od, gd, ad) = (
        spec.observation.flat_dim(),
        spec.goal.flat_dim(),
        spec.action.flat_dim(),
    );
    let eps = spec.goal_tolerance;
    let id = od + 2 * gd;
    let mut obs = vec![0.0; od];
    let mut achieved = vec![0.0; gd];
    let mut input = vec![0.0; id];
    let mut next_input = vec![0.0; id];
    let mut action = vec![0.0; ad];
    let mode = if learn {
        ActMode::Explore
    } else {
        ActMode::Deterministic
    };
    env.observe(&mut obs);
    env.achieved_goal(&mut achieved);
    agent_input(&obs, goal, &achieved, &mut input);
    let start_phase = env.phase();
    let mut reward_sum = 0.0;
    for step in 1..=budget {
        agent.act(&input, mode, rng, &mut action);
        let out = env.step(&action, rng, &mut obs);
        env.achieved_goal(&mut achieved);
        let advanced = env.phase() > start_phase;
        let reached_goal = if target {
            advanced
        } else {
            !advanced && env.goal_distance(&achieved, goal) <= eps
        };
        reward_sum += out.reward;
        if learn {
            let bonus = if reached_goal {
                env.subgoal_reward(layer)
            } else {
                0.0
            };
            agent_input(&obs, goal, &achieved, &mut next_input);
            let terminated = out.terminated || reached_goal;
            let truncated = !terminated && (out.truncated || step == budget || advanced);
            let t = Transition {
                obs: &input,
                action: &action,
                reward: out.reward + bonus,
                next_obs: &next_input,
                terminated,
                truncated,
            };
            agent.observe(&t);
            sink(&t);
            std::mem::swap(&mut input, &mut next_input);
        } else {
            agent_input(&obs, goal, &achieved, &mut input);
        }
        if out.terminated || out.truncated || reached_goal || advanced {
            return SubtaskResult {
                steps: step,
                reached: reached_goal || advanced,
                env_ended: out.terminated || out.truncated,
                terminated: out.terminated,
                solved: out.success,
                reward: reward_sum,
                collided: env.collided(),
            };
        }
    }
    SubtaskResult {
        steps: budget,
        reached: false,
        env_ended: false,
        terminated: false,
        solved: false,
        reward: reward_sum,
        collided: false,
    }
}

/// One flat (single-layer) episode from the environment's current state,
/// the way the `sac` method trains and every method is tested: for each phase
/// in turn the agent aims at the phase target with the layer-0 sub-task
/// budget ([`super::subtask_budget`]); when evaluating (`learn = false`) the
/// last phase keeps the rest of the horizon, as in the EAT-C test protocol.
/// The caller resets the environment first.
pub fn flat_episode<E: GoalEnv + ?Sized, A: Agent + ?Sized>(
    env: &mut E,
    agent: &mut A,
    rng: &mut Rng,
    learn: bool,
    sink: &mut dyn FnMut(&Transition<'_>),
) -> super::EvalEpisode {
    let gd = env.spec().goal.flat_dim();
    let horizon = env.spec().horizon;
    let (mut start, mut target) = (vec![0.0; gd], vec![0.0; gd]);
    let budget = super::subtask_budget(env, 0);
    let phases = env.phases();
    let mut out = super::EvalEpisode::default();
    for p in 0..phases {
        if env.phase() > p {
            continue;
        }
        env.phase_endpoints(p, &mut start, &mut target);
        let b = if !learn && p + 1 == phases {
            horizon
        } else {
            budget
        };
        let r = run_subtask(env, agent, rng, &target, true, b, 0, learn, sink);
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
