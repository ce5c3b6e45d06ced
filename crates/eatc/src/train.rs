//! The training loop around the generic trainer: progress bar, metrics rows
//! (at every evaluation point, and training-statistics rows every
//! `trainer.log_every` steps between them), checkpoints, resume, final
//! summary.

use crate::run_dir::RunDir;
use anyhow::{anyhow, Context, Result};
use eatc_core::trainer::{Counters, EvalReport, Strategy};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Set (by the SIGINT/SIGTERM handler in `main`) to ask the loop to save a
/// checkpoint at the next safe point and stop.
pub fn stop_flag() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// The run stopped early on request (Ctrl-C, SIGTERM) after saving a
/// checkpoint; `main` exits with code 130.
#[derive(Debug)]
pub struct Interrupted {
    /// Environment steps in the saved checkpoint.
    pub env_steps: u64,
    /// The run folder.
    pub dir: std::path::PathBuf,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted: checkpoint saved at {} env steps; continue with `eatc train --resume {}`",
            self.env_steps,
            self.dir.display()
        )
    }
}

impl std::error::Error for Interrupted {}

/// Loop bookkeeping saved with every checkpoint.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct LoopState {
    /// Next environment step at which to evaluate.
    pub next_eval: u64,
    /// Next environment step at which to checkpoint.
    pub next_checkpoint: u64,
    /// Next environment step at which to write a training-statistics row
    /// (0 in checkpoints written before this field existed: the first
    /// iteration writes one).
    #[serde(default)]
    pub next_log: u64,
    /// Wall time spent before this process (seconds).
    pub wall_time: f64,
    /// Evaluation rows written.
    pub rows: u64,
    /// Environment steps at this checkpoint (0 in checkpoints written
    /// before this field existed).
    #[serde(default)]
    pub env_steps: u64,
    /// The run had spent its step budget when this checkpoint was written
    /// (its final row and `summary.json` are written).
    #[serde(default)]
    pub finished: bool,
}

/// The last evaluation, for the summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Environment steps trained.
    pub env_steps: u64,
    /// Wall time in seconds (over all resumed parts).
    pub wall_time: f64,
    /// The final evaluation.
    pub eval: EvalReport,
}

fn put(row: &mut Map<String, Value>, key: &str, v: f64) {
    let v = if v.is_finite() {
        Value::from(v)
    } else {
        Value::Null
    };
    row.insert(key.to_string(), v);
}

/// One metrics row from an evaluation and the counters since the last row.
pub fn metrics_row(
    env_steps: u64,
    episodes: u64,
    wall: f64,
    sps: f64,
    eval: &EvalReport,
    c: &Counters,
) -> Map<String, Value> {
    let mut row = row_head(env_steps, episodes, wall, sps);
    for (name, r) in [
        ("heldout_env", &eval.heldout_env),
        ("heldout_task", &eval.heldout_task),
    ] {
        put(&mut row, &format!("charts/success_{name}"), r.success_rate);
        put(&mut row, &format!("charts/return_{name}"), r.mean_return);
        put(
            &mut row,
            &format!("charts/collision_rate_{name}"),
            r.collision_rate,
        );
        put(
            &mut row,
            &format!("charts/episode_length_{name}"),
            r.mean_steps,
        );
        put(
            &mut row,
            &format!("charts/progress_{name}"),
            r.mean_progress,
        );
        put(
            &mut row,
            &format!("charts/last_phase_reached_{name}"),
            r.last_phase_episodes as f64 / r.tasks.max(1) as f64,
        );
        put(
            &mut row,
            &format!("charts/last_phase_closure_{name}"),
            if r.last_phase_episodes == 0 {
                f64::NAN
            } else {
                r.mean_last_phase_closure
            },
        );
    }
    let ratio = |a: u64, b: u64| {
        if b == 0 {
            f64::NAN
        } else {
            a as f64 / b as f64
        }
    };
    put(
        &mut row,
        "charts/train_layer_success",
        ratio(c.layers_solved, c.layers),
    );
    put(
        &mut row,
        "charts/train_subtask_success",
        ratio(c.subtasks_reached, c.subtasks),
    );
    put(&mut row, "planner/replans", c.replans as f64);
    put(
        &mut row,
        "planner/subgoals_already_reached",
        c.subgoals_already_reached as f64,
    );
    put(&mut row, "charts/tasks_seen", c.tasks_seen as f64);
    put(
        &mut row,
        "eg/protected_rate",
        ratio(c.protected, c.proposals),
    );
    put(&mut row, "eg/proposals", c.proposals as f64);
    if c.counterfactual_steps > 0 {
        put(
            &mut row,
            "eg/counterfactual_steps",
            c.counterfactual_steps as f64,
        );
    }
    put(
        &mut row,
        "eg/infeasible_rate",
        ratio(c.infeasible, c.proposals),
    );
    put(
        &mut row,
        "eg/return",
        if c.eg_episodes == 0 {
            f64::NAN
        } else {
            c.eg_return_sum / c.eg_episodes as f64
        },
    );
    for (k, (meas, pred, n)) in c.layer_costs.iter().enumerate() {
        if *n > 0 {
            put(
                &mut row,
                &format!("planner/cost_measured_l{k}"),
                meas / *n as f64,
            );
            put(
                &mut row,
                &format!("planner/cost_predicted_l{k}"),
                pred / *n as f64,
            );
            if let Some(b) = c.bisect_costs.get(k) {
                put(
                    &mut row,
                    &format!("planner/cost_predicted_bisect_l{k}"),
                    b / *n as f64,
                );
            }
        }
    }
    learner_stats(&mut row, c);
    row
}

/// The learners' statistics of `c` under their metric keys
/// ([`learner_key`]).
fn learner_stats(row: &mut Map<String, Value>, c: &Counters) {
    for (component, stats) in [
        ("agent", &c.agent_stats),
        ("planner", &c.planner_stats),
        ("eg", &c.eg_stats),
    ] {
        for (k, v) in &stats.0 {
            put(row, &learner_key(component, k), *v);
        }
    }
}

/// The metric key of a learner's statistic `name` reported by `component`
/// (`agent`, `planner`, `eg`), the one scheme of docs/RUNS.md:
///
/// - a loss (`…_loss`) goes under `losses/<component>_<name>`
///   (`losses/agent_critic_loss`, `losses/planner_cost_loss`);
/// - anything else under `<component>/<name>` (`agent/alpha`);
/// - a curriculum teacher's statistics (`teacher/…`, reported with the
///   agent's; VDS, ALP-GMM) and POET's (`poet/…`) belong to the generator
///   side, `eg`: `eg/vds_disagreement_mean`, `eg/poet_population`,
///   `losses/eg_vds_q_loss`;
/// - any other `/` inside a name becomes `_` (`high/critic_loss` of the
///   hierarchical baseline's high level: `losses/agent_high_critic_loss`).
pub fn learner_key(component: &str, name: &str) -> String {
    let (component, name) = match name.split_once('/') {
        Some(("teacher", rest)) => ("eg", rest.replace('/', "_")),
        Some(("poet", rest)) => ("eg", format!("poet_{}", rest.replace('/', "_"))),
        _ => (component, name.replace('/', "_")),
    };
    if name.ends_with("_loss") {
        format!("losses/{component}_{name}")
    } else {
        format!("{component}/{name}")
    }
}

/// A training-statistics row between evaluations: the row's coordinates,
/// `perf/sps` since the previous row and the learners' latest statistics,
/// without evaluation metrics or the counters (those stay with the
/// evaluation rows, summed since the previous evaluation).
pub fn training_row(
    env_steps: u64,
    episodes: u64,
    wall: f64,
    sps: f64,
    c: &Counters,
) -> Map<String, Value> {
    let mut row = row_head(env_steps, episodes, wall, sps);
    learner_stats(&mut row, c);
    row
}

/// The columns every metrics row starts with: steps, episodes, wall time
/// and throughput.
fn row_head(env_steps: u64, episodes: u64, wall: f64, sps: f64) -> Map<String, Value> {
    let mut row = Map::new();
    row.insert("env_steps".into(), env_steps.into());
    row.insert("episodes".into(), episodes.into());
    put(&mut row, "wall_time", wall);
    put(&mut row, "perf/sps", sps);
    row
}

/// The numeric values of a metrics row as TensorBoard scalars at its
/// `env_steps`: keys keep their `section/name` form; the two bare keys go
/// under `perf/` (`perf/episodes`, `perf/wall_time`).
pub fn tensorboard_scalars(row: &Map<String, Value>) -> Vec<(&str, f32)> {
    row.iter()
        .filter(|(k, _)| k.as_str() != "env_steps")
        .filter_map(|(k, v)| {
            let v = v.as_f64()? as f32;
            let tag = match k.as_str() {
                "episodes" => "perf/episodes",
                "wall_time" => "perf/wall_time",
                k => k,
            };
            Some((tag, v))
        })
        .collect()
}

/// Write a checkpoint of everything needed to continue exactly: the loop's
/// bookkeeping (`loop.json`) and the strategy's whole state.
pub fn save_checkpoint<S: Strategy + ?Sized>(dir: &RunDir, tr: &S, ls: &LoopState) -> Result<()> {
    dir.save_checkpoint(|ck| {
        std::fs::write(ck.join("loop.json"), serde_json::to_string(ls)?)?;
        tr.save(ck).context("saving the checkpoint")?;
        Ok(())
    })?;
    Ok(())
}

/// Load the checkpoint at `ck` into the strategy; a corrupt or truncated file
/// is an error naming it (the run folder is left as it is).
pub fn load_checkpoint<S: Strategy + ?Sized>(ck: &Path, tr: &mut S) -> Result<LoopState> {
    let p = ck.join("loop.json");
    let text = std::fs::read_to_string(&p)
        .with_context(|| format!("reading checkpoint file {}", p.display()))?;
    let ls: LoopState = serde_json::from_str(&text)
        .map_err(|e| anyhow!("checkpoint file {} is corrupt: {e}", p.display()))?;
    tr.load(ck).context("loading the checkpoint")?;
    Ok(ls)
}

/// Train until the step budget is spent, evaluating, logging and
/// checkpointing on the way.
pub fn run<S: Strategy + ?Sized>(
    dir: &RunDir,
    tr: &mut S,
    mut ls: LoopState,
    quiet: bool,
) -> Result<Summary> {
    let cfg = tr.config().clone();
    if ls.rows > 0 && tr.done() {
        // a finished run resumed (`main` says so before building anything;
        // this guards older checkpoints): nothing is evaluated or written
        let path = dir.file("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("the run is finished but {} is unreadable", path.display()))?;
        return serde_json::from_str(&text)
            .map_err(|e| anyhow!("the run is finished but {} is corrupt: {e}", path.display()));
    }
    // a fresh run's folder is cleared and written only now that every
    // component was built from the config
    dir.commit()?;
    let t0 = Instant::now();
    let pb = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(cfg.total_env_steps)
    };
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} steps  {msg}  ETA {eta}",
        )
        .expect("valid template"),
    );
    pb.set_position(tr.env_steps());
    let mut last = (tr.env_steps(), 0.0f64);
    let mut eval = EvalReport::default();
    // every process appends to a fresh TensorBoard event file beside metrics.jsonl
    let mut events = crate::tensorboard::EventWriter::create(dir.path())?;
    if ls.rows == 0 && tr.env_steps() == 0 {
        // the curve starts at step 0
        ls.next_eval = 0;
    }
    loop {
        let wall = ls.wall_time + t0.elapsed().as_secs_f64();
        if tr.env_steps() >= ls.next_eval || tr.done() {
            eval = tr.evaluate(cfg.eval_tasks).context("evaluation failed")?;
            let counters = tr.take_counters();
            let sps = (tr.env_steps() - last.0) as f64 / (wall - last.1).max(1e-9);
            last = (tr.env_steps(), wall);
            let row = metrics_row(tr.env_steps(), tr.episodes(), wall, sps, &eval, &counters);
            dir.append_metrics(&row)?;
            events.scalars(tr.env_steps(), &tensorboard_scalars(&row))?;
            ls.rows += 1;
            ls.next_eval = (tr.env_steps() / cfg.eval_every + 1) * cfg.eval_every;
            if let Some(k) = tr.env_steps().checked_div(cfg.log_every) {
                ls.next_log = (k + 1) * cfg.log_every;
            }
            pb.set_message(format!(
                "success(new envs) {:.2}  steps/s {:.0}",
                eval.heldout_env.success_rate, sps
            ));
            tracing::info!(
                env_steps = tr.env_steps(),
                success = eval.heldout_env.success_rate,
                "evaluation"
            );
        } else if cfg.log_every > 0 && tr.env_steps() >= ls.next_log {
            let sps = (tr.env_steps() - last.0) as f64 / (wall - last.1).max(1e-9);
            last = (tr.env_steps(), wall);
            let row = training_row(tr.env_steps(), tr.episodes(), wall, sps, tr.counters());
            dir.append_metrics(&row)?;
            events.scalars(tr.env_steps(), &tensorboard_scalars(&row))?;
            ls.next_log = (tr.env_steps() / cfg.log_every + 1) * cfg.log_every;
        }
        let stop = stop_flag().load(Ordering::SeqCst);
        if tr.env_steps() >= ls.next_checkpoint || tr.done() || stop {
            if tr.env_steps() >= ls.next_checkpoint || tr.done() {
                ls.next_checkpoint =
                    (tr.env_steps() / cfg.checkpoint_every + 1) * cfg.checkpoint_every;
            }
            let mut saved = ls;
            saved.wall_time = wall;
            saved.env_steps = tr.env_steps();
            saved.finished = tr.done();
            save_checkpoint(dir, tr, &saved)?;
        }
        if tr.done() {
            break;
        }
        if stop {
            pb.finish_and_clear();
            return Err(Interrupted {
                env_steps: tr.env_steps(),
                dir: dir.path().to_path_buf(),
            }
            .into());
        }
        if let Err(e) = tr.train_task() {
            let step = tr.env_steps();
            return Err(
                anyhow::Error::new(e).context(format!("training failed at env step {step}"))
            );
        }
        pb.set_position(tr.env_steps().min(cfg.total_env_steps));
    }
    pb.finish_and_clear();
    let summary = Summary {
        env_steps: tr.env_steps(),
        wall_time: ls.wall_time + t0.elapsed().as_secs_f64(),
        eval,
    };
    dir.write_atomic("summary.json", &serde_json::to_string_pretty(&summary)?)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::Stats;

    #[test]
    fn learner_statistics_follow_the_one_key_scheme() {
        for (component, name, key) in [
            ("agent", "critic_loss", "losses/agent_critic_loss"),
            ("agent", "alpha", "agent/alpha"),
            ("agent", "high/actor_loss", "losses/agent_high_actor_loss"),
            ("agent", "teacher/vds_q_loss", "losses/eg_vds_q_loss"),
            (
                "agent",
                "teacher/vds_disagreement_mean",
                "eg/vds_disagreement_mean",
            ),
            ("agent", "poet/population", "eg/poet_population"),
            ("planner", "cost_loss", "losses/planner_cost_loss"),
            ("planner", "log_std", "planner/log_std"),
            ("eg", "value_loss", "losses/eg_value_loss"),
            ("eg", "poet/archive", "eg/poet_archive"),
        ] {
            assert_eq!(learner_key(component, name), key);
        }
    }

    #[test]
    fn a_training_row_has_learner_statistics_and_no_evaluation_or_counters() {
        let c = Counters {
            agent_stats: Stats(vec![("critic_loss".into(), 0.5)]),
            proposals: 4,
            replans: 2,
            ..Default::default()
        };
        let row = training_row(1000, 7, 2.0, 500.0, &c);
        let mut keys: Vec<&str> = row.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "env_steps",
                "episodes",
                "losses/agent_critic_loss",
                "perf/sps",
                "wall_time"
            ]
        );
        assert!(!crate::run_dir::is_eval_row(&row));
        let eval = metrics_row(1000, 7, 2.0, 500.0, &EvalReport::default(), &c);
        assert!(crate::run_dir::is_eval_row(&eval));
        for k in [
            "charts/train_layer_success",
            "planner/replans",
            "eg/proposals",
        ] {
            assert!(eval.contains_key(k), "{k}");
        }
        assert!(!eval
            .keys()
            .any(|k| k.starts_with("train/") || k.starts_with("reach/")));
    }
}
