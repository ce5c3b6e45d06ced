//! One training episode: top-down construction (Alg. 4), bottom-up traversal
//! with the generator and REACH (Alg. 5), and the planner's credit assignment.

use super::{subtask_budget, EpisodeOutcome, SubtaskResult, Trainer};
use super::{GeneratorPolicy, GeneratorReward, GeneratorSchedule, LayerSchedule, Storage};
use crate::{
    ActMode, Agent, EnvGenerator, MidpointSample, Perturbable, Perturbation, Planner, Restore,
    SegmentRecord, TaskRef, TrainError,
};
use rand::Rng as _;

/// One entry of a layer's working sequence of sub-goals.
#[derive(Debug, Clone)]
pub(super) struct Item {
    /// Phase the sub-goal belongs to.
    pub phase: usize,
    /// Index of the tree segment (within its phase's layer) it completes or
    /// subdivides.
    pub seg: usize,
    /// The sub-goal.
    pub goal: Vec<f32>,
    /// Whether it is the phase target (reached when the environment advances
    /// its phase rather than by distance).
    pub target: bool,
    /// Segments of the layer it stands for (more than one for the target of
    /// a phase the planner does not split, `TrainerConfig::subgoal_phases`):
    /// its step budget is this many sub-task budgets.
    pub span: usize,
}

/// Per-attempt bookkeeping of a layer: costs per (phase, segment).
struct LayerCosts {
    costs: Vec<Vec<Option<f32>>>,
    /// Cost of an unexecuted segment for the logged layer cost: the failure
    /// cost when the layer was given up or cut, 0 when the task was solved
    /// before reaching it.
    unexecuted: f32,
    /// Environment return of the layer, retried tries included.
    ret: f32,
}

impl<E, A, P, G> Trainer<E, A, P, G>
where
    E: Perturbable + Restore,
    A: Agent,
    P: Planner,
    G: EnvGenerator,
{
    /// The layer-`k` sequence of sub-goals over all phases; a phase that
    /// `planned` leaves out contributes its target alone, spanning the
    /// layer's segments of that phase.
    pub(super) fn layer_items(
        trees: &[crate::SubgoalTree],
        k: usize,
        planned: impl Fn(usize) -> bool,
    ) -> Vec<Item> {
        let mut items = Vec::new();
        for (phase, tree) in trees.iter().enumerate() {
            let last = 1usize << tree.depth();
            let segments = tree.layer_segments(k).count();
            if !planned(phase) {
                items.push(Item {
                    phase,
                    seg: segments - 1,
                    goal: tree.point(last).to_vec(),
                    target: true,
                    span: segments,
                });
                continue;
            }
            for (seg, (_, to)) in tree.layer_segments(k).enumerate() {
                items.push(Item {
                    phase,
                    seg,
                    goal: tree.point(to).to_vec(),
                    target: to == last,
                    span: 1,
                });
            }
        }
        items
    }

    /// Whether `item` is an interior sub-goal the environment's achieved
    /// goal is already within reach of ([`crate::GoalEnv::subgoal_reached`]),
    /// so that its sub-task would end on its first step whatever the agent
    /// does (a phase target never is: it is reached by the environment
    /// advancing its phase). `achieved` receives the achieved goal.
    pub(super) fn already_reached(&self, item: &Item, achieved: &mut [f32]) -> bool {
        self.env.achieved_goal(achieved);
        !item.target && self.env.subgoal_reached(achieved, &item.goal)
    }

    /// Run the agent on `task` (see [`super::run_subtask`]); training steps
    /// are counted and shown to the teacher.
    pub(super) fn run_subtask(&mut self, task: &super::Subtask<'_>) -> SubtaskResult {
        let teacher = &mut self.teacher;
        let r = super::run_subtask(
            &mut self.env,
            &mut self.agent,
            &mut self.state.rng,
            task,
            &mut |t| {
                if let Some(tc) = teacher.as_mut() {
                    tc.observe(t);
                }
            },
        );
        if task.learn.is_some() {
            self.state.env_steps += r.steps as u64;
        }
        r
    }

    /// The `time-cost` generator reward the agent would have earned on the
    /// sub-task `item` from the environment state `before` (without the
    /// proposal just applied): run with a copy of the trainer's RNG (so the
    /// perturbed run that follows sees the same random numbers), exploring
    /// as in training, nothing stored or learned. Leaves the environment as
    /// it was when called (perturbed).
    fn counterfactual_time_cost(
        &mut self,
        before: &E::State,
        item: &Item,
        layer: usize,
        budget: usize,
    ) -> f32 {
        let perturbed = self.env.save_state();
        self.env.restore_state(before);
        let mut rng = self.state.rng.clone();
        let storage = self.cfg.storage();
        let r = super::run_subtask(
            &mut self.env,
            &mut Unlearning(&mut self.agent),
            &mut rng,
            &super::Subtask {
                sample: false,
                goal: &item.goal,
                target: item.target,
                next_goal: None,
                next_subgoal: None,
                budget,
                layer,
                learn: Some(Storage {
                    hindsight: 0,
                    ..storage
                }),
                pursue: self.cfg.subgoal_shaping,
                goal_slots: self.cfg.goal_slots,
                target_flag: self.cfg.target_flag,
            },
            &mut |_| {},
        );
        self.state.counters.counterfactual_steps += r.steps as u64;
        self.env.restore_state(&perturbed);
        GeneratorReward::TimeCost.of(r.reached, r.steps, budget)
    }

    /// One episode on `task`; returns whether layer 0 solved it.
    pub(super) fn episode(&mut self, task: TaskRef) -> Result<bool, TrainError> {
        let spec = self.env.spec().clone();
        let gd = spec.goal.flat_dim();
        // a config built in code has not been through the wiring's check
        if let Err(e) = self.cfg.validate_for_env(&spec.name, self.env.phases()) {
            return Err(TrainError::new("trainer", e));
        }
        let mut obs = vec![0.0; spec.observation.flat_dim()];
        self.env.reset(task, &mut self.state.rng, &mut obs);
        if let Some(t) = self.teacher.as_mut() {
            if let Some(p) = t.prepare(&mut self.env, &mut self.state.rng) {
                self.state.counters.proposals += 1;
                if p == Perturbation::RevertedInfeasible {
                    self.state.counters.infeasible += 1;
                }
            }
        }
        let e0 = self.env.save_state();
        let steps_before = self.state.env_steps;
        self.state.last_theta0 = self.env.params_snapshot();
        self.state.last_theta = vec![None; self.cfg.effective_depth() + 1];
        let mut ctx = vec![0.0; spec.context_dim];
        self.env.context(&mut ctx);
        let depth = self.cfg.effective_depth();

        // --- top-down (Alg. 4) ------------------------------------------------
        let (mut start, mut target) = (vec![0.0; gd], vec![0.0; gd]);
        let mut trees = Vec::new();
        let mut pending = Vec::new();
        for p in 0..self.env.phases() {
            self.env.phase_endpoints(p, &mut start, &mut target);
            let tree = self.build_tree(
                &start,
                &target,
                &ctx,
                ActMode::Explore,
                true,
                &mut pending,
                p,
            )?;
            trees.push(tree);
        }
        self.state.last_tree = (0..=depth)
            .map(|k| trees.iter().flat_map(|t| t.layer_points(k)).collect())
            .collect();
        self.state.last_task = Some(task);

        // --- bottom-up (Alg. 5) -----------------------------------------------
        let mut measured: Vec<Vec<Vec<Option<f32>>>> = vec![Vec::new(); depth + 1];
        let mut unexecuted = vec![0.0f32; depth + 1];
        let mut solved0 = false;
        let mut ret0 = 0.0f32;
        // without the bottom-up curriculum only the bottom layer runs (SGT-PG)
        let lowest = if self.cfg.components.bottom_up {
            0
        } else {
            depth
        };
        // the layers this episode runs, in order; the last is the hardest
        let layers: Vec<usize> = match self.cfg.layers {
            LayerSchedule::All => (lowest..=depth).rev().collect(),
            LayerSchedule::One => vec![self.state.rng.random_range(lowest..=depth)],
        };
        let hardest = layers[layers.len() - 1];
        for &k in &layers {
            let (solved, costs) = self.run_layer(k, &trees, &e0, &ctx)?;
            measured[k] = costs.costs;
            unexecuted[k] = costs.unexecuted;
            if k == hardest {
                solved0 = solved;
                ret0 = costs.ret;
            }
        }
        if let Some(t) = self.teacher.as_mut() {
            t.episode_end(&EpisodeOutcome {
                task,
                ret: ret0,
                solved: solved0,
                steps: (self.state.env_steps - steps_before) as usize,
            });
        }

        // --- credit assignment (docs/DESIGN.md §2) ----------------------------------------
        if self.state.counters.layer_costs.len() < depth + 1 {
            self.state
                .counters
                .layer_costs
                .resize(depth + 1, (0.0, 0.0, 0));
        }
        if hardest > 0 {
            // the bottom layer only (SGT-PG) and the one-layer schedule:
            // a coarser segment's cost is the sum of the run layer's segments
            // it spans, where all of them ran
            for k in 0..hardest {
                let span = 1usize << (hardest - k);
                measured[k] = measured[hardest]
                    .iter()
                    .map(|bottom| {
                        bottom
                            .chunks(span)
                            .map(|c| c.iter().copied().sum::<Option<f32>>())
                            .collect()
                    })
                    .collect();
            }
        }
        let planner = &self.planner;
        let mids = charge_midpoints(
            &pending,
            &trees,
            &measured,
            &ctx,
            |a, b| planner.segment_cost(a, b, &ctx),
            |l, r| planner.charge(l, r),
        );
        // per-layer measured vs predicted cost of the whole layer path (paper
        // Fig. 5b); a segment the layer never reached counts as failed (or 0
        // when the task was solved first), so the measured cost needs no model
        let bisections: Vec<_> = trees.iter().map(|t| self.bisection(t)).collect();
        for &k in &layers {
            let (mut meas, mut pred) = (0.0f64, 0.0f64);
            for (phase, tree) in trees.iter().enumerate() {
                for (seg, (a, b)) in tree.layer_segments(k).enumerate() {
                    let p = self
                        .planner
                        .segment_cost(tree.point(a), tree.point(b), &ctx)
                        as f64;
                    pred += p;
                    meas += measured[k]
                        .get(phase)
                        .and_then(|c| c.get(seg).copied().flatten())
                        .map_or(unexecuted[k] as f64, f64::from);
                }
            }
            let slot = &mut self.state.counters.layer_costs[k];
            slot.0 += meas;
            slot.1 += pred;
            slot.2 += 1;
            // the bisecting prior the planner starts from, priced by the same
            // cost model: a trained planner should plan cheaper layers
            let bisect: f64 = bisections
                .iter()
                .map(|b| {
                    b.layer_segments(k)
                        .map(|(x, y)| {
                            self.planner.segment_cost(b.point(x), b.point(y), &ctx) as f64
                        })
                        .sum::<f64>()
                })
                .sum();
            let costs = &mut self.state.counters.bisect_costs;
            if costs.len() < depth + 1 {
                costs.resize(depth + 1, 0.0);
            }
            costs[k] += bisect;
        }
        self.state.midpoints = mids;
        Ok(solved0)
    }

    /// Bottom-up traversal of layer `k` with the generator and bounded REACH.
    fn run_layer(
        &mut self,
        k: usize,
        trees: &[crate::SubgoalTree],
        e0: &E::State,
        ctx: &[f32],
    ) -> Result<(bool, LayerCosts), TrainError> {
        let gd = self.env.spec().goal.flat_dim();
        let mut seq = Self::layer_items(trees, k, |p| self.cfg.plans_phase(p));
        let uses_eg = self.cfg.components.generator;
        let max_replans = if self.cfg.components.uses_reach() {
            self.cfg.max_replans
        } else {
            0
        };
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let mut achieved = vec![0.0; gd];
        let mut prev = vec![0.0; gd];
        let pdim = self.env.perturbation_obs_dim();
        let mut s_e = vec![0.0; super::generator_state_dim(&self.env)];
        let mut b = vec![0.0; self.env.perturbation_space().flat_dim()];
        let mut protected = Vec::new();
        let mut replans = 0;
        let mut layer_steps = 0usize;
        let phases = trees.len();
        // restore E_0 and s0 (Alg. 5 line 5)
        self.env.restore_state(e0);
        self.env.observe(&mut obs);
        let layer_budget = subtask_budget(&self.env, k);
        let mut acc: Vec<Vec<Option<f32>>> = vec![vec![None; 1 << k]; phases];
        // the reward of the last proposal, collected over the sub-tasks it
        // covers (one, or a phase's with `GeneratorSchedule::PerPhase`): sum
        // and count; the generator receives their mean
        let mut pending_eg: Option<(f32, usize)> = None;
        let per_phase = self.cfg.generator_schedule == GeneratorSchedule::PerPhase;
        // the environment's scripted adversary proposes in π_e's place, which
        // then neither proposes nor learns
        let scripted = self.cfg.generator_policy == GeneratorPolicy::Scripted;
        // the phase of the last proposal (`GeneratorSchedule::PerPhase`)
        let mut proposed_phase: Option<usize> = None;
        // GeneratorReward::Counterfactual: the unperturbed run's time-cost
        // reward for the current proposal (NaN: the proposal changed nothing)
        let mut baseline_r_e: Option<f32> = None;
        let mut eg_return = 0.0f64;
        let mut ret = 0.0f32;
        let mut solved = false;
        trees[0].point(0).clone_into(&mut prev);
        // REACH retries a failed sub-task from the state it started in, in the
        // environment the generator made for it: the items up to this index
        // are pieces of a retried sub-task and get no new proposal
        let mut retrying_through: Option<usize> = None;
        let mut idx = 0;
        while idx < seq.len() {
            if self.env.phase() > seq[idx].phase {
                idx += 1;
                continue; // phase finished early: its remaining sub-goals are moot
            }
            if self.env.phase() < seq[idx].phase {
                break; // cannot happen: a phase target is reached only by advancing
            }
            let budget = layer_budget * seq[idx].span;
            let item_phase = seq[idx].phase;
            if self.already_reached(&seq[idx], &mut achieved) {
                self.state.counters.subgoals_already_reached += 1;
                if self.cfg.skip_reached_subgoals {
                    // reached at no cost: no sub-task, no proposal, no reward
                    let item = &seq[idx];
                    let slot = &mut acc[item.phase][item.seg];
                    *slot = Some(slot.unwrap_or(0.0));
                    prev.copy_from_slice(&item.goal);
                    idx += 1;
                    continue;
                }
            }
            let retry = retrying_through.is_some_and(|j| idx <= j);
            let perturbed_phase = uses_eg && self.cfg.perturbs_phase(item_phase);
            let proposes =
                perturbed_phase && !retry && !(per_phase && proposed_phase == Some(item_phase));
            if proposes {
                if let Some((sum, n)) = pending_eg.take() {
                    let r = sum / n as f32;
                    eg_return += r as f64;
                    if !scripted {
                        self.generator.reward(r, false);
                    }
                }
                proposed_phase = Some(item_phase);
                // the sub-task the proposal is for: this one, or with
                // `PerPhase` the rest of the phase, up to its target
                let goal = if per_phase {
                    &seq[idx..]
                        .iter()
                        .take_while(|it| it.phase == item_phase)
                        .last()
                        .expect("the current item is of its phase")
                        .goal
                } else {
                    &seq[idx].goal
                };
                self.env.perturbation_obs(&mut s_e[..pdim]);
                s_e[pdim..pdim + gd].copy_from_slice(&prev);
                s_e[pdim + gd..pdim + 2 * gd].copy_from_slice(goal);
                s_e[pdim + 2 * gd..].copy_from_slice(&achieved);
                if scripted {
                    // the zero action changes nothing; the scripted
                    // adversary proposes at `scripted_rate`
                    let rate = self.cfg.scripted_rate;
                    if rate >= 1.0 || self.state.rng.random::<f32>() < rate {
                        self.env.scripted_proposal(&mut b);
                    } else {
                        b.fill(0.0);
                    }
                } else {
                    self.generator
                        .propose(&s_e, ActMode::Explore, &mut self.state.rng, &mut b);
                }
                self.state.counters.proposals += 1;
                // the sub-goals still ahead in this layer must stay reachable
                protected.clear();
                for it in &seq[idx..] {
                    protected.extend_from_slice(&it.goal);
                }
                let paired = self.cfg.generator_reward == GeneratorReward::Counterfactual;
                let unperturbed =
                    paired.then(|| (self.env.save_state(), self.env.params_snapshot()));
                let outcome = self.env.perturb_protecting(&b, &protected);
                match outcome {
                    Perturbation::Accepted => {}
                    Perturbation::RevertedInfeasible => self.state.counters.infeasible += 1,
                    Perturbation::RevertedProtected => self.state.counters.protected += 1,
                }
                baseline_r_e = match unperturbed {
                    Some((before, theta)) => {
                        let changed = outcome == Perturbation::Accepted
                            && (theta.is_none() || theta != self.env.params_snapshot());
                        changed
                            .then(|| self.counterfactual_time_cost(&before, &seq[idx], k, budget))
                    }
                    None => None,
                }
                .or(paired.then_some(f32::NAN));
            }
            // where REACH restarts if this sub-task fails (Alg. 5 line 27:
            // s0 is the state the last reached sub-goal left the agent in);
            // a phase the planner does not split gets no REACH midpoint
            // either (`TrainerConfig::subgoal_phases`)
            let may_retry = max_replans > replans && self.cfg.plans_phase(item_phase);
            let s_start = may_retry.then(|| self.env.save_state());
            let item = seq[idx].clone();
            // when this sub-task's phase advances with the task going on
            // (its key step reached, or passed while pursuing an interior
            // sub-goal) the transition bootstraps into the goal pursued
            // next: the next phase's first sub-goal
            let next_goal = seq[idx + 1..]
                .iter()
                .find(|next| next.phase > item.phase)
                .map(|next| super::NextGoal {
                    goal: next.goal.as_slice(),
                    target: next.target,
                });
            // with chained sub-goals a reached interior sub-goal bootstraps
            // into the layer's next goal of the same phase
            let next_subgoal = seq
                .get(idx + 1)
                .filter(|next| self.cfg.chain_subgoals && !item.target && next.phase == item.phase)
                .map(|next| super::NextGoal {
                    goal: next.goal.as_slice(),
                    target: next.target,
                });
            let storage = self.cfg.storage();
            let r = self.run_subtask(&super::Subtask {
                sample: false,
                goal: &item.goal,
                target: item.target,
                next_goal,
                next_subgoal,
                budget,
                layer: k,
                learn: Some(storage),
                pursue: self.cfg.subgoal_shaping,
                goal_slots: self.cfg.goal_slots,
                target_flag: self.cfg.target_flag,
            });
            layer_steps += r.steps;
            ret += r.reward;
            let cost = if r.reached {
                r.steps as f32
            } else {
                budget as f32 * (1.0 + self.cfg.failure_penalty)
            };
            self.push_segment(SegmentRecord {
                start: achieved.clone(),
                end: item.goal.clone(),
                ctx: ctx.to_vec(),
                cost,
                success: r.reached,
                layer: k,
            });
            self.state.counters.subtasks += 1;
            if r.reached {
                self.state.counters.subtasks_reached += 1;
            }
            if perturbed_phase && !retry {
                let mut r_e = self.cfg.generator_reward.of(r.reached, r.steps, budget);
                // the paired reward: minus the unperturbed run's; a proposal
                // that changed nothing (NaN) earns 0
                if let Some(base) = baseline_r_e.take() {
                    r_e = if base.is_nan() { 0.0 } else { r_e - base };
                }
                let (sum, n) = pending_eg.unwrap_or((0.0, 0));
                pending_eg = Some((sum + r_e, n + 1));
            }
            let reach = !r.reached && !r.solved && !r.env_ended;
            if let (true, Some(s_start)) = (reach, s_start) {
                // REACH: a temporary midpoint between where the sub-task
                // started and its goal; the failed try is not charged to the
                // segment, which costs the pieces that complete it
                replans += 1;
                self.state.counters.replans += 1;
                self.env.restore_state(&s_start);
                let mut g = vec![0.0; gd];
                self.planner.propose(
                    &achieved,
                    &item.goal,
                    ctx,
                    ActMode::Explore,
                    &mut self.state.rng,
                    &mut g,
                );
                if g.iter().any(|v| !v.is_finite()) {
                    crate::midpoint(&achieved, &item.goal, &mut g);
                }
                self.env.project_subgoal(&mut g);
                seq.insert(
                    idx,
                    Item {
                        phase: item.phase,
                        seg: item.seg,
                        goal: g,
                        target: false,
                        span: 1,
                    },
                );
                retrying_through = Some(retrying_through.map_or(idx, |j| j.max(idx)) + 1);
                continue;
            }
            let slot = &mut acc[item.phase][item.seg];
            *slot = Some(slot.unwrap_or(0.0) + cost);
            prev.copy_from_slice(&item.goal);
            if r.solved {
                solved = true;
                break;
            }
            // an interior sub-goal REACH gave up on is skipped, as in the test
            // protocol: the layer goes on from where the agent is, so its
            // later sub-tasks and phases are still trained; a phase target
            // cannot be skipped (the environment still waits for the key step)
            if r.env_ended || (!r.reached && item.target) {
                break;
            }
            idx += 1;
            if !r.reached {
                // with the rest of its segment: the temporary sub-goals
                // inserted for it, up to the segment's phase target if it has one
                while seq
                    .get(idx)
                    .is_some_and(|it| it.phase == item.phase && it.seg == item.seg && !it.target)
                {
                    idx += 1;
                }
            }
        }
        if uses_eg {
            if let Some((sum, n)) = pending_eg.take() {
                let r = sum / n as f32;
                eg_return += r as f64;
                if !scripted {
                    self.generator.reward(r, true);
                }
            }
            self.state.counters.eg_return_sum += eg_return;
            self.state.counters.eg_episodes += 1;
        }
        self.state.counters.layers += 1;
        if solved {
            self.state.counters.layers_solved += 1;
        }
        // learn after each layer (Alg. 5 line 11)
        let updates = (layer_steps as f32 * self.cfg.updates_per_step).round() as usize;
        let mut stats = self.agent.train(updates, &mut self.state.rng)?;
        if let Some(t) = self.teacher.as_mut() {
            for (k, v) in t.train(&mut self.state.rng)?.0 {
                stats.set(&format!("teacher/{k}"), v);
            }
        }
        if !stats.0.is_empty() {
            self.state.counters.agent_stats = stats;
        }
        if uses_eg && !scripted {
            let stats = self.generator.train(&mut self.state.rng)?;
            if !stats.0.is_empty() {
                self.state.counters.eg_stats = stats;
            }
        }
        self.state.last_theta[k] = self.env.params_snapshot();
        let unexecuted = if solved {
            0.0
        } else {
            layer_budget as f32 * (1.0 + self.cfg.failure_penalty)
        };
        Ok((
            solved,
            LayerCosts {
                costs: acc,
                unexecuted,
                ret,
            },
        ))
    }

    /// The tree of `tree`'s endpoints whose every midpoint bisects its
    /// parents (projected like a planner's sub-goal).
    fn bisection(&self, tree: &crate::SubgoalTree) -> crate::SubgoalTree {
        let last = 1usize << tree.depth();
        let mut b = crate::SubgoalTree::new(tree.point(0), tree.point(last), tree.depth());
        let mut g = vec![0.0; tree.dim()];
        for k in 1..=tree.depth() {
            let mids: Vec<_> = b.layer_midpoints(k).collect();
            for (l, m, r) in mids {
                crate::midpoint(b.point(l), b.point(r), &mut g);
                self.env.project_subgoal(&mut g);
                b.set(m, &g);
            }
        }
        b
    }

    fn push_segment(&mut self, rec: SegmentRecord) {
        if self.state.segments.len() >= self.cfg.planner_data_capacity {
            self.state.segments.pop_front();
        }
        self.state.segments.push_back(rec);
    }
}

/// A midpoint sampled in top-down construction: (phase, layer, left parent,
/// midpoint, raw sample) — tree array indices.
pub(crate) type Pending = (usize, usize, usize, usize, Vec<f32>);

/// Credit assignment (docs/DESIGN.md §2): a midpoint inserted between (a, b) at layer k
/// is charged its two child segments of layer k, `charge(c(a, g), c(g, b))` (the
/// planner's [`Planner::charge`], by default the sum); a segment's cost is the
/// measured one where layer k executed it, else `model(a, b)`.
pub(crate) fn charge_midpoints(
    pending: &[Pending],
    trees: &[crate::SubgoalTree],
    measured: &[Vec<Vec<Option<f32>>>],
    ctx: &[f32],
    model: impl Fn(&[f32], &[f32]) -> f32,
    charge: impl Fn(f32, f32) -> f32,
) -> Vec<MidpointSample> {
    let cost = |phase: usize, k: usize, seg: usize, a: &[f32], b: &[f32]| {
        measured
            .get(k)
            .and_then(|m| m.get(phase))
            .and_then(|c| c.get(seg).copied().flatten())
            .unwrap_or_else(|| model(a, b))
    };
    pending
        .iter()
        .map(|(phase, k, l, m, raw)| {
            let tree = &trees[*phase];
            let s = 1usize << (tree.depth() - k);
            let r = m + s;
            let c = charge(
                cost(*phase, *k, l / s, tree.point(*l), tree.point(*m)),
                cost(*phase, *k, m / s, tree.point(*m), tree.point(r)),
            );
            MidpointSample {
                a: tree.point(*l).to_vec(),
                b: tree.point(r).to_vec(),
                ctx: ctx.to_vec(),
                sample: raw.clone(),
                layer: *k,
                cost: c,
            }
        })
        .collect()
}

/// An agent that acts as the wrapped one and learns nothing: the
/// counterfactual sub-tasks of [`GeneratorReward::Counterfactual`] explore
/// as training does but store no transition.
struct Unlearning<'a, A>(&'a mut A);

impl<A: Agent> Agent for Unlearning<'_, A> {
    fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut crate::Rng, action: &mut [f32]) {
        self.0.act(input, mode, rng, action);
    }
    fn observe(&mut self, _: &crate::Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut crate::Rng) -> Result<crate::Stats, TrainError> {
        Ok(crate::Stats::default())
    }
}
