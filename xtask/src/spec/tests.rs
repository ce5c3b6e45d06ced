use super::sweep_file::literal;
use super::sweep_file::Override;
use super::*;
use anyhow::Result;
use std::path::Path;

#[test]
fn override_literals_round_trip_through_toml() {
    for (v, want) in [
        (toml::Value::Float(f64::INFINITY), "inf"),
        (toml::Value::Float(f64::NEG_INFINITY), "-inf"),
        (toml::Value::Float(f64::NAN), "nan"),
        (toml::Value::Float(0.25), "0.25"),
        (toml::Value::Integer(3), "3"),
        (toml::Value::String("a\"b".into()), "'a\"b'"),
    ] {
        let lit = literal(&v).unwrap();
        assert_eq!(lit, want);
        // what `eatc --set key=LIT` parses back
        let back: toml::Table = format!("k = {lit}").parse().unwrap();
        match (&back["k"], &v) {
            (toml::Value::Float(a), toml::Value::Float(b)) => {
                assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}")
            }
            (a, b) => assert_eq!(a, b),
        }
    }
}

const GOOD: &str = r#"
description = "test"
preset = "smoke"
methods = ["eatc", "sac", "poet"]
benchmarks = ["pusher", "gridworld-salad"]
seeds = [0, 1]
threads = 2

[overrides]
trainer.total_env_steps = 2000
"trainer.eval_every" = 500

[benchmark_overrides.pusher]
env = { n_obstacles = 4 }

[method_overrides.sac]
agent.lr = 1e-3
agent.name = "x y"

[[report.curve]]
id = "fig"
title = "Success"
metric = "charts/success_heldout_env"

[[report.table]]
id = "t2"
title = "Table 2"
columns = [
  { header = "Random", summary = "eval.heldout_env.success_rate" },
  { header = "Train", metric = "charts/success_heldout_task" },
]
scale = 100
bars = true

[[report.table]]
id = "t9"
title = "Table 9"
metric = "eg/infeasible_rate"
at_fractions = [0.5, 1.0]
"#;

fn parse(text: &str) -> Result<Sweep> {
    Sweep::parse(text, "stem", Path::new("/exp"))
}

fn err(text: &str) -> String {
    format!("{:#}", parse(text).unwrap_err())
}

#[test]
fn parses_a_full_sweep_file() {
    let s = parse(GOOD).unwrap();
    assert_eq!(s.name, "stem");
    assert_eq!(s.preset, "smoke");
    assert_eq!(s.seeds, vec![0, 1]);
    assert_eq!(s.threads, 2);
    let keys: Vec<_> = s.overrides.iter().map(Override::arg).collect();
    assert_eq!(
        keys,
        vec!["trainer.total_env_steps=2000", "trainer.eval_every=500"]
    );
    assert_eq!(
        s.benchmark_overrides["pusher"],
        vec![Override {
            key: "env.n_obstacles".into(),
            value: "4".into()
        }]
    );
    let sac: Vec<_> = s.method_overrides["sac"]
        .iter()
        .map(Override::arg)
        .collect();
    assert_eq!(sac, vec!["agent.lr=0.001", "agent.name=\"x y\""]);
    assert_eq!(s.report.curves.len(), 1);
    assert_eq!(s.report.tables.len(), 2);
    assert_eq!(s.report.tables[0].scale, 100.0);
    assert_eq!(
        s.report.tables[1].kind,
        TableKind::AtSteps {
            metric: "eg/infeasible_rate".into(),
            at: StepPoints::Fractions(vec![0.5, 1.0])
        }
    );
}

#[test]
fn runs_are_seed_major_with_layered_overrides() {
    let s = parse(GOOD).unwrap();
    let runs = s.runs();
    assert_eq!(runs.len(), 3 * 2 * 2);
    assert_eq!(runs[0].label(), "eatc/pusher/seed-0");
    assert_eq!(runs[1].label(), "sac/pusher/seed-0");
    assert_eq!(runs[6].label(), "eatc/pusher/seed-1");
    let sac_pusher = &runs[1];
    let keys: Vec<_> = sac_pusher
        .overrides
        .iter()
        .map(|o| o.key.as_str())
        .collect();
    assert_eq!(
        keys,
        vec![
            "trainer.total_env_steps",
            "trainer.eval_every",
            "env.n_obstacles",
            "agent.lr",
            "agent.name"
        ]
    );
    let salad_eatc = &runs[3];
    assert_eq!(salad_eatc.benchmark, "gridworld-salad");
    assert_eq!(salad_eatc.overrides.len(), 2);
}

#[test]
fn run_folder_layout() {
    let s = parse(GOOD).unwrap();
    let r = &s.runs()[4];
    let sweep_dir = Path::new("runs").join(&s.name);
    assert_eq!(
        r.dir(&sweep_dir),
        Path::new("runs/stem/sac/gridworld-salad/seed-0")
    );
    assert_eq!(
        r.log(&sweep_dir),
        Path::new("runs/stem/logs/sac--gridworld-salad--seed-0.log")
    );
}

#[test]
fn train_and_resume_arguments_follow_the_eatc_contract() {
    let s = parse(GOOD).unwrap();
    let r = &s.runs()[1];
    let a = s.train_args(r, Path::new("runs/x"), true);
    let joined = a.join(" ");
    assert_eq!(
        joined,
        "train --env pusher --method sac --preset smoke --seed 0 \
         --set trainer.total_env_steps=2000 --set trainer.eval_every=500 \
         --set env.n_obstacles=4 --set agent.lr=0.001 --set agent.name=\"x y\" \
         --out runs/x --threads 2 --quiet --force"
    );
    assert!(!s
        .train_args(r, Path::new("d"), false)
        .contains(&"--force".to_string()));
    assert_eq!(
        s.resume_args(Path::new("runs/x")).join(" "),
        "train --resume runs/x --threads 2 --quiet"
    );
}

#[test]
fn seed_ranges_and_names() {
    let s = parse(&GOOD.replace(
        "seeds = [0, 1]",
        "seeds = { start = 3, count = 3 }\nname = \"my-sweep\"",
    ))
    .unwrap();
    assert_eq!(s.seeds, vec![3, 4, 5]);
    assert_eq!(s.name, "my-sweep");
}

#[test]
fn unknown_method_is_an_error_naming_the_entry() {
    let e = err(&GOOD.replace("\"poet\"]", "\"poet\", \"dqn\"]"));
    assert!(e.contains("methods[3] = \"dqn\": unknown"), "{e}");
}

#[test]
fn later_baselines_are_accepted() {
    let text = GOOD.replace(
        "[\"eatc\", \"sac\", \"poet\"]",
        "[\"alp-gmm\", \"poet\", \"ecological\", \"hrl\", \"vds\", \"sgt-pg\", \"eatc-eg-poet\", \"alp-gmm-all\", \"sac\"]",
    );
    assert_eq!(parse(&text).unwrap().methods.len(), 9);
}

#[test]
fn unknown_benchmark_is_an_error_naming_the_entry() {
    let e = err(&GOOD.replace("\"gridworld-salad\"]", "\"gridworld-salat\"]"));
    assert!(
        e.contains("benchmarks[1] = \"gridworld-salat\": unknown"),
        "{e}"
    );
}

#[test]
fn empty_lists_are_errors() {
    let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = []"));
    assert!(e.contains("seeds: the seed list is empty"), "{e}");
    let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = { count = 0 }"));
    assert!(e.contains("seed list is empty"), "{e}");
    let e = err(&GOOD.replace("seeds = [0, 1]\n", ""));
    assert!(e.contains("seeds: missing"), "{e}");
    let e = err(&GOOD.replace("methods = [\"eatc\", \"sac\", \"poet\"]", "methods = []"));
    assert!(e.contains("methods = []"), "{e}");
}

#[test]
fn bad_seeds_are_errors() {
    let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = [0, -1]"));
    assert!(e.contains("seeds[1] = -1"), "{e}");
    let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = [2, 2]"));
    assert!(e.contains("seeds[1] = 2: listed twice"), "{e}");
}

#[test]
fn bad_overrides_are_errors_naming_the_entry() {
    let e = err(&GOOD.replace("agent.lr = 1e-3", "agent.lr = { a = [[1]] }"));
    assert!(e.contains("method_overrides.sac.agent.lr.a"), "{e}");
    let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "\"trainer..x\" = 500"));
    assert!(e.contains("bad override key \"trainer..x\""), "{e}");
    let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "run.seed = 3"));
    assert!(
        e.contains("overrides.run.seed: set by the sweep itself"),
        "{e}"
    );
    let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "trainer.method = \"sac\""));
    assert!(
        e.contains("overrides.trainer.method: set by the sweep itself"),
        "{e}"
    );
    let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "x = 1979-05-27"));
    assert!(
        e.contains("overrides.x = 1979-05-27: bad override value"),
        "{e}"
    );
    let e = err(&GOOD.replace("[method_overrides.sac]", "[method_overrides.no-eg]"));
    assert!(
        e.contains("method_overrides.no-eg: method `no-eg` is not in"),
        "{e}"
    );
    let e = err(&GOOD.replace("[benchmark_overrides.pusher]", "[benchmark_overrides.arm]"));
    assert!(e.contains("benchmark_overrides.arm"), "{e}");
}

#[test]
fn bad_top_level_entries_are_errors() {
    let e = err(&GOOD.replace("preset = \"smoke\"", "preset = \"huge\""));
    assert!(e.contains("preset = \"huge\": unknown preset"), "{e}");
    let e = err(&GOOD.replace("threads = 2", "threads = 2\nthreds = 3"));
    assert!(e.contains("threds"), "{e}");
    let e = err(&GOOD.replace("threads = 2", "threads = 0"));
    assert!(e.contains("threads = 0"), "{e}");
}

#[test]
fn bad_report_entries_are_errors() {
    let e = err(&GOOD.replace("at_fractions = [0.5, 1.0]", "at_fractions = [1.5]"));
    assert!(e.contains("report.table[1].at_fractions: 1.5"), "{e}");
    let e = err(&GOOD.replace("id = \"t9\"", "id = \"t2\""));
    assert!(e.contains("report.table[1].id = \"t2\": used twice"), "{e}");
    let e = err(&GOOD.replace(
        "metric = \"charts/success_heldout_env\"\n",
        "metric = \"m\"\nmethods = [\"hrl\"]\n",
    ));
    assert!(e.contains("report.curve[0].methods[0] = \"hrl\""), "{e}");
    let e = err(&GOOD.replace(
        "{ header = \"Train\", metric = \"charts/success_heldout_task\" }",
        "{ header = \"Train\" }",
    ));
    assert!(e.contains("report.table[0].columns[1] (\"Train\")"), "{e}");
}

mod shipped {
    use super::*;

    /// Every shipped sweep file is valid, and every paper result has a
    /// `small` and a `paper` variant with the same methods and benchmarks.
    #[test]
    fn every_shipped_sweep_file_is_valid_and_paired() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
        let mut names = Vec::new();
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = Sweep::load(&p).unwrap_or_else(|e| panic!("{e:#}"));
                assert!(!s.description.is_empty(), "{}", p.display());
                names.push((s.name.clone(), s));
            }
        }
        names.sort_by(|a, b| a.0.cmp(&b.0));
        for result in [
            "fig3a-pusher",
            "fig3b-table2-ablation",
            "fig4-grid",
            "table1-arm",
            "table9-infeasible",
            "table10-eg-poet",
            "table11-alp-gmm-all",
        ] {
            let get = |preset: &str| {
                names
                    .iter()
                    .find(|(n, _)| *n == format!("{result}-{preset}"))
                    .map(|(_, s)| s)
                    .unwrap_or_else(|| panic!("experiments/{result}-{preset}.toml missing"))
            };
            let (small, paper) = (get("small"), get("paper"));
            assert_eq!(small.preset, "small");
            assert_eq!(paper.preset, "paper");
            assert_eq!(small.methods, paper.methods, "{result}");
            assert_eq!(small.benchmarks, paper.benchmarks, "{result}");
            assert!(!paper.report.tables.is_empty() || !paper.report.curves.is_empty());
        }
        let smoke = &names.iter().find(|(n, _)| n == "smoke").unwrap().1;
        assert_eq!(smoke.preset, "smoke");
    }
}

/// Random and mutated sweep files parse to an error, never a panic.
mod fuzz {
    use crate::spec::Sweep;
    use crate::testutil::SMOKE;
    use proptest::prelude::*;
    use std::path::Path;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

        #[test]
        fn a_mutated_sweep_file_is_an_error_or_a_sweep(
            edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
            cut in any::<usize>(),
        ) {
            let mut b = SMOKE.as_bytes().to_vec();
            for (i, v) in edits {
                let n = b.len();
                b[i % n] = v;
            }
            if cut % 3 == 0 {
                let n = b.len();
                b.truncate(cut / 3 % (n + 1));
            }
            let text = String::from_utf8_lossy(&b);
            let _ = Sweep::parse(&text, "fuzz", Path::new("."));
        }

        #[test]
        fn random_text_is_an_error(text in "\\PC{0,200}") {
            let _ = Sweep::parse(&text, "fuzz", Path::new("."));
        }
    }
}
