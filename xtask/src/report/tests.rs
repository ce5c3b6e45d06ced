use super::plot::fmt_axis_steps;
use super::stats::mean_std;
use super::*;
use crate::testutil::{temp_dir, TempDir};
use serde_json::Value;

/// Write a run with the given (env_steps, success) points and final
/// summary values.
fn write_run(root: &Path, m: &str, b: &str, seed: u64, pts: &[(u64, f64)], env: f64, coll: f64) {
    let d = root.join(m).join(b).join(format!("seed-{seed}"));
    fs::create_dir_all(&d).unwrap();
    let mut t = String::new();
    for (x, y) in pts {
        t.push_str(&format!(
            "{{\"env_steps\": {x}, \"charts/success_heldout_env\": {y}, \"eg/infeasible_rate\": {}}}\n",
            y / 10.0
        ));
    }
    fs::write(d.join("metrics.jsonl"), t).unwrap();
    fs::write(
        d.join("summary.json"),
        format!("{{\"env_steps\": {}, \"eval\": {{\"heldout_env\": {{\"success_rate\": {env}, \"collision_rate\": {coll}}}, \"heldout_task\": {{\"success_rate\": 0.9}}}}}}", pts.last().unwrap().0),
    )
    .unwrap();
}

const SPEC: &str = r#"
description = "fixture"
preset = "small"
methods = ["eatc", "sac"]
benchmarks = ["arm"]
seeds = [0, 1, 2]

[[report.curve]]
id = "fig"
title = "Success"
metric = "charts/success_heldout_env"
y_label = "success rate"

[[report.table]]
id = "table1"
title = "Table 1"
columns = [
  { header = "Average Collision Rate", summary = "eval.heldout_env.collision_rate" },
  { header = "Success Rate", summary = "eval.heldout_env.success_rate" },
]
bars = true

[[report.table]]
id = "table9"
title = "Table 9"
metric = "eg/infeasible_rate"
at_fractions = [0.5, 1.0]
scale = 100
decimals = 2
unit = "%"
"#;

fn fixture(tag: &str) -> TempDir {
    let root = temp_dir(tag);
    fs::write(root.join("sweep.toml"), SPEC).unwrap();
    // eatc: success 0.8, 0.9, 1.0 → mean 0.9, std 0.1
    write_run(
        &root,
        "eatc",
        "arm",
        0,
        &[(0, 0.0), (1000, 0.4), (2000, 0.8)],
        0.8,
        0.2,
    );
    write_run(
        &root,
        "eatc",
        "arm",
        1,
        &[(0, 0.0), (1000, 0.5), (2000, 0.9)],
        0.9,
        0.3,
    );
    write_run(
        &root,
        "eatc",
        "arm",
        2,
        &[(0, 0.0), (1000, 0.6), (2000, 1.0)],
        1.0,
        0.1,
    );
    // sac: two seeds finished, one unfinished (no summary)
    write_run(
        &root,
        "sac",
        "arm",
        0,
        &[(0, 0.0), (1000, 0.1), (2000, 0.2)],
        0.2,
        0.5,
    );
    write_run(
        &root,
        "sac",
        "arm",
        1,
        &[(0, 0.0), (1000, 0.3), (2000, 0.4)],
        0.4,
        0.7,
    );
    write_run(&root, "sac", "arm", 2, &[(0, 0.0), (1000, 0.9)], 0.9, 0.9);
    fs::remove_file(root.join("sac/arm/seed-2/summary.json")).unwrap();
    root
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn mean_and_sample_std() {
    let s = mean_std(&[0.8, 0.9, 1.0]).unwrap();
    assert!(close(s.mean, 0.9) && close(s.std, 0.1) && s.n == 3);
    let s = mean_std(&[2.0]).unwrap();
    assert!(close(s.std, 0.0));
    assert!(mean_std(&[]).is_none());
}

#[test]
fn the_report_on_fixture_metrics_gives_the_expected_means_and_stds() {
    let root = fixture("report");
    let files = generate(&root, None, false).unwrap();
    let t1 = &files.tables[0];
    assert_eq!(t1.headers, vec!["Average Collision Rate", "Success Rate"]);
    let (m, cells) = &t1.rows[0];
    assert_eq!(m, "eatc");
    let coll = cells[0].unwrap();
    assert!(close(coll.mean, 0.2) && close(coll.std, 0.1), "{coll:?}");
    let succ = cells[1].unwrap();
    assert!(close(succ.mean, 0.9) && close(succ.std, 0.1), "{succ:?}");
    // sac: only the two finished seeds count
    let sac = t1.rows[1].1[1].unwrap();
    assert_eq!(sac.n, 2);
    assert!(
        close(sac.mean, 0.3) && close(sac.std, 0.02f64.sqrt()),
        "{sac:?}"
    );
    let md = t1.markdown();
    assert!(
        md.contains("| Methods | Average Collision Rate | Success Rate |"),
        "{md}"
    );
    assert!(
        md.contains("| EAT-C | 0.200 ± 0.100 | 0.900 ± 0.100 |"),
        "{md}"
    );
    assert!(
        md.contains("| SAC | 0.600 ± 0.141 (n=2) | 0.300 ± 0.141 (n=2) |"),
        "{md}"
    );
    // Table 9: at 50% and 100% of the longest run (1000 and 2000 steps), in %
    let t9 = &files.tables[1];
    assert_eq!(t9.headers, vec!["1k", "2k"]);
    let at1k = t9.rows[0].1[0].unwrap();
    assert!(close(at1k.mean, 5.0) && close(at1k.std, 1.0), "{at1k:?}");
    let md9 = t9.markdown();
    assert!(md9.contains("| Env. Steps | 1k | 2k |"), "{md9}");
    assert!(
        md9.contains("| EAT-C | 5.00 % ± 1.00 % | 9.00 % ± 1.00 % |"),
        "{md9}"
    );
    // files
    let out = root.join("report");
    for f in [
        "README.md",
        "aggregate.json",
        "table1.md",
        "table9.md",
        "fig.png",
        "fig.svg",
        "table1-bars.png",
        "table1-bars.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let png = fs::read(out.join("fig.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = fs::read_to_string(out.join("fig.svg")).unwrap();
    assert!(
        svg.contains("EAT-C") && svg.contains("<polygon"),
        "legend and std band"
    );
    let readme = fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("5 of 6 runs finished"), "{readme}");
    assert!(
        readme.contains("Missing or unfinished: sac/arm/seed-2."),
        "{readme}"
    );
    assert!(readme.contains("![Success](fig.png)"), "{readme}");
    let agg: Value =
        serde_json::from_str(&fs::read_to_string(out.join("aggregate.json")).unwrap()).unwrap();
    let p = &agg["fig"]["eatc"][1];
    assert_eq!(p["env_steps"], 1000.0);
    assert!(close(p["mean"].as_f64().unwrap(), 0.5));
    assert!(close(p["std"].as_f64().unwrap(), 0.1));
}

#[test]
fn fractions_are_of_the_configured_budget() {
    let root = fixture("report-budget");
    for seed in 0..3 {
        let d = root.join(format!("eatc/arm/seed-{seed}"));
        fs::write(d.join("config.toml"), "[trainer]\ntotal_env_steps = 4000\n").unwrap();
    }
    let data = load(&root, false).unwrap();
    let t9 = compute_table(&data.sweep.report.tables[1], "arm", &data, false);
    // 50% and 100% of 4000 steps (the runs stopped at 2000)
    assert_eq!(t9.headers, vec!["2k", "4k"]);
    let at2k = t9.rows[0].1[0].unwrap();
    assert!(close(at2k.mean, 9.0) && close(at2k.std, 1.0), "{at2k:?}");
    assert!(
        t9.rows[0].1[1].is_none(),
        "the runs did not reach 4000 steps"
    );
}

#[test]
fn unfinished_runs_are_included_on_request() {
    let root = fixture("report-unfinished");
    let data = load(&root, true).unwrap();
    assert_eq!(data.runs.len(), 6);
    let rs: Vec<&RunData> = data.runs.iter().filter(|r| r.method == "sac").collect();
    // misaligned steps: resampled on the common range [0, 1000]
    let c = aggregate_curve_against(&rs, "env_steps", "charts/success_heldout_env", 1.0);
    assert_eq!(c.len(), 100);
    let last = c.last().unwrap();
    assert!(close(last.x, 1000.0));
    let s = mean_std(&[0.1, 0.3, 0.9]).unwrap();
    assert!(
        close(last.mean, s.mean) && close(last.std, s.std),
        "{last:?}"
    );
}

#[test]
fn aligned_curves_keep_their_steps_and_scale() {
    let root = fixture("report-curve");
    let data = load(&root, false).unwrap();
    let rs: Vec<&RunData> = data.runs.iter().filter(|r| r.method == "eatc").collect();
    let c = aggregate_curve_against(&rs, "env_steps", "charts/success_heldout_env", 100.0);
    let xs: Vec<f64> = c.iter().map(|p| p.x).collect();
    assert_eq!(xs, vec![0.0, 1000.0, 2000.0]);
    assert!(close(c[2].mean, 90.0) && close(c[2].std, 10.0));
}

#[test]
fn value_at_interpolates_and_tolerates_a_short_end() {
    let r = RunData {
        method: "eatc".into(),
        benchmark: "arm".into(),
        seed: 0,
        metrics: vec![
            serde_json::json!({"env_steps": 980, "charts": {"x": 1.0}})
                .as_object()
                .unwrap()
                .clone(),
            serde_json::json!({"env_steps": 1990, "charts": {"x": 2.0}})
                .as_object()
                .unwrap()
                .clone(),
        ],
        summary: None,
        budget: None,
    };
    assert!(close(
        r.value_at("charts/x", 1000.0).unwrap(),
        1.0 + 20.0 / 1010.0
    ));
    assert_eq!(r.value_at("charts/x", 2000.0), Some(2.0));
    assert!(close(r.value_at("charts/x", 1485.0).unwrap(), 1.5));
    assert_eq!(
        r.value_at("charts/x", 900.0),
        None,
        "before the first evaluation"
    );
    assert_eq!(
        r.value_at("charts/x", 2200.0),
        None,
        "well past the last evaluation"
    );
    assert_eq!(r.final_value(&Source::Metric("charts/x".into())), Some(2.0));
    assert_eq!(r.final_steps(), Some(1990.0));
}

#[test]
fn a_sweep_folder_without_spec_is_discovered() {
    let root = fixture("report-discover");
    fs::remove_file(root.join("sweep.toml")).unwrap();
    let files = generate(&root, None, false).unwrap();
    assert_eq!(files.figures, vec!["success".to_string()]);
    assert_eq!(files.tables[0].rows.len(), 2);
}

#[test]
fn step_formatting() {
    assert_eq!(fmt_axis_steps(1200.0), "1.2k");
    assert_eq!(fmt_axis_steps(2_500_000.0), "2.5M");
    assert_eq!(fmt_axis_steps(3000.0), "3k");
    assert_eq!(fmt_steps(2_000_000.0), "2.0 million");
    assert_eq!(fmt_steps(7_500_000.0), "7.5 million");
    assert_eq!(fmt_steps(20_000.0), "20k");
    assert_eq!(fmt_steps(2_500.0), "2.5k");
    assert_eq!(fmt_steps(400.0), "400");
}

#[test]
fn a_curve_can_be_drawn_against_another_metric() {
    let root = temp_dir("report-x");
    let spec = SPEC.replace(
        "y_label = \"success rate\"\n",
        "y_label = \"success rate\"\nx = \"charts/tasks_seen\"\n",
    );
    fs::write(root.join("sweep.toml"), spec).unwrap();
    for seed in 0..3u64 {
        let d = root.join("eatc").join("arm").join(format!("seed-{seed}"));
        fs::create_dir_all(&d).unwrap();
        // the middle row has no tasks count: it is skipped, not read as 0
        let rows = format!(
            "{{\"env_steps\": 0, \"charts/tasks_seen\": 0, \"charts/success_heldout_env\": 0.0}}\n\
             {{\"env_steps\": 500, \"charts/success_heldout_env\": 0.5}}\n\
             {{\"env_steps\": 1000, \"charts/tasks_seen\": 40, \"charts/success_heldout_env\": 0.{seed}}}\n"
        );
        fs::write(d.join("metrics.jsonl"), rows).unwrap();
    }
    let data = load(&root, true).unwrap();
    let rs: Vec<&RunData> = data.runs.iter().collect();
    let c = aggregate_curve_against(&rs, "charts/tasks_seen", "charts/success_heldout_env", 1.0);
    let xs: Vec<f64> = c.iter().map(|p| p.x).collect();
    assert_eq!(xs, vec![0.0, 40.0]);
    assert!(close(c[1].mean, 0.1), "{c:?}");
    let sw = crate::spec::Sweep::load(&root.join("sweep.toml")).unwrap();
    assert_eq!(sw.report.curves[0].x, "charts/tasks_seen");
}

#[test]
fn rows_without_the_metric_are_skipped_and_old_key_names_are_read() {
    // an evaluation row, a training-statistics row (no evaluation metric),
    // an evaluation row written under the old key names
    let rows = [
        r#"{"env_steps": 0, "charts/success_heldout_env": 0.0, "losses/agent_critic_loss": 1.0}"#,
        r#"{"env_steps": 500, "perf/sps": 100.0, "losses/agent_critic_loss": 0.5}"#,
        r#"{"env_steps": 1000, "charts/success_heldout_env": 0.5, "agent/critic_loss": 0.25,
            "train/layer_success": 0.75, "reach/replans": 3, "agent/teacher_vds_q_loss": 0.1,
            "agent/teacher_vds_buffer": 7, "eg/eg_archive": 2, "agent/alpha": 0.2}"#,
    ];
    let root = temp_dir("report-train-rows");
    let d = root.join("eatc/arm/seed-0");
    fs::create_dir_all(&d).unwrap();
    let text: String = rows.iter().map(|r| r.replace('\n', " ") + "\n").collect();
    fs::write(d.join("metrics.jsonl"), text).unwrap();
    let r = RunData::load(&d, "eatc", "arm", 0).unwrap();
    assert_eq!(
        r.series("charts/success_heldout_env"),
        vec![(0.0, 0.0), (1000.0, 0.5)]
    );
    assert_eq!(r.value_at("charts/success_heldout_env", 500.0), Some(0.25));
    assert_eq!(
        r.series("losses/agent_critic_loss"),
        vec![(0.0, 1.0), (500.0, 0.5), (1000.0, 0.25)]
    );
    for (key, v) in [
        ("charts/train_layer_success", 0.75),
        ("planner/replans", 3.0),
        ("losses/eg_vds_q_loss", 0.1),
        ("eg/vds_buffer", 7.0),
        ("eg/poet_archive", 2.0),
        ("agent/alpha", 0.2),
    ] {
        assert_eq!(r.series(key), vec![(1000.0, v)], "{key}");
    }
    assert_eq!(r.final_steps(), Some(1000.0));
}
