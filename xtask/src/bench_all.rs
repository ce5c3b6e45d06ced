//! `cargo xtask bench all`: every benchmark, one JSON summary and a Markdown
//! table.
//!
//! Each benchmark example prints its figure as its last stdout line, one JSON
//! object `{"bench": …, "value": …, "unit": …, …}` (docs/DESIGN.md §8). This collects
//! those lines into `target/bench/summary.json` and renders
//! `target/bench/summary.md` (the table for `docs/PERFORMANCE.md`). A failing
//! benchmark is recorded and does not stop the others.

use anyhow::{bail, Context, Result};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// One benchmark of the table: (name, package, example, what it measures).
pub type Bench = (&'static str, &'static str, &'static str, &'static str);

/// What one benchmark gave.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// Benchmark name.
    pub name: String,
    /// Package of the example.
    pub package: String,
    /// What it measures.
    pub what: String,
    /// Its JSON line, or why there is none.
    pub result: Result<Map<String, Value>, String>,
    /// Wall time of building and running it.
    pub seconds: f64,
}

/// The last non-empty line of `stdout` as a benchmark JSON object with
/// `bench`, a numeric `value` and `unit`.
pub fn last_json_line(stdout: &str) -> Result<Map<String, Value>> {
    let Some(line) = stdout.lines().rev().find(|l| !l.trim().is_empty()) else {
        bail!("no output");
    };
    let v: Value = serde_json::from_str(line.trim())
        .with_context(|| format!("last line is not JSON: {line:?}"))?;
    let Value::Object(m) = v else {
        bail!("last line is not a JSON object: {line:?}");
    };
    if !m.get("bench").is_some_and(Value::is_string) {
        bail!("last line has no string `bench`: {line:?}");
    }
    if !m.get("value").is_some_and(Value::is_number) {
        bail!("last line has no numeric `value`: {line:?}");
    }
    if !m.get("unit").is_some_and(Value::is_string) {
        bail!("last line has no string `unit`: {line:?}");
    }
    Ok(m)
}

/// Build and run every benchmark with `cargo` (a `cargo` command factory).
pub fn run_all(benches: &[Bench], cargo: impl Fn() -> Command) -> Vec<BenchResult> {
    let mut out = Vec::new();
    for (i, (name, pkg, example, what)) in benches.iter().enumerate() {
        eprintln!(
            "[{}/{}] bench {name} ({pkg} --example {example})",
            i + 1,
            benches.len()
        );
        let t0 = Instant::now();
        let mut cmd = cargo();
        cmd.args(["run", "--release", "-q", "-p", pkg, "--example", example])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let result = match cmd.output() {
            Err(e) => Err(format!("could not start cargo: {e}")),
            Ok(o) => {
                let stdout = String::from_utf8_lossy(&o.stdout);
                eprint!("{stdout}");
                if !o.status.success() {
                    Err(format!("exited with {}", o.status))
                } else {
                    last_json_line(&stdout).map_err(|e| format!("{e:#}"))
                }
            }
        };
        if let Err(e) = &result {
            eprintln!("bench {name} FAILED: {e}");
        }
        out.push(BenchResult {
            name: name.to_string(),
            package: pkg.to_string(),
            what: what.to_string(),
            result,
            seconds: t0.elapsed().as_secs_f64(),
        });
    }
    out
}

fn git_rev(root: &Path) -> Option<String> {
    let o = Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .current_dir(root)
        .output()
        .ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// The JSON summary.
pub fn summary_json(results: &[BenchResult], root: &Path) -> Value {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    json!({
        "generated_unix": unix,
        "git_rev": git_rev(root),
        "machine": {
            "os": std::env::consts::OS,
            "arch": std::env::consts::ARCH,
            "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        },
        "benches": results.iter().map(|r| {
            let mut e = json!({
                "name": r.name,
                "package": r.package,
                "what": r.what,
                "seconds": (r.seconds * 10.0).round() / 10.0,
            });
            match &r.result {
                Ok(m) => e["result"] = Value::Object(m.clone()),
                Err(err) => e["error"] = Value::String(err.clone()),
            }
            e
        }).collect::<Vec<_>>(),
    })
}

fn fmt_value(v: &Value) -> String {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.fract() != 0.0 && x.abs() < 1e15 => {
                let digits = if x.abs() >= 100.0 {
                    1
                } else if x.abs() >= 1.0 {
                    3
                } else {
                    4
                };
                format!("{x:.digits$}")
            }
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The Markdown table: benchmark, value, unit, what, other fields.
pub fn markdown(results: &[BenchResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| benchmark | value | unit | measures | details |");
    let _ = writeln!(s, "|---|---:|---|---|---|");
    for r in results {
        match &r.result {
            Ok(m) => {
                let details: Vec<String> = m
                    .iter()
                    .filter(|(k, _)| !["bench", "value", "unit"].contains(&k.as_str()))
                    .map(|(k, v)| format!("{k}={}", fmt_value(v)))
                    .collect();
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} |",
                    r.name,
                    fmt_value(&m["value"]),
                    fmt_value(&m["unit"]),
                    r.what,
                    details.join(", ")
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "| {} | — | — | {} | FAILED: {} |",
                    r.name,
                    r.what,
                    e.replace('|', "\\|")
                );
            }
        }
    }
    s
}

/// Write `summary.json` and `summary.md` into `dir`.
pub fn write(results: &[BenchResult], root: &Path, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let j = dir.join("summary.json");
    std::fs::write(
        &j,
        serde_json::to_string_pretty(&summary_json(results, root))? + "\n",
    )
    .with_context(|| format!("writing {}", j.display()))?;
    let m = dir.join("summary.md");
    std::fs::write(&m, markdown(results)).with_context(|| format!("writing {}", m.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::temp_dir;

    #[test]
    fn the_last_json_line_is_the_result() {
        let out = "warming up\n{\"bench\": \"x\", \"value\": 1}\nmedian of 5\n{\"bench\": \"gemm\", \"value\": 41.25, \"unit\": \"GFLOP/s\", \"n\": 512}\n\n";
        let m = last_json_line(out).unwrap();
        assert_eq!(m["bench"], "gemm");
        assert_eq!(m["n"], 512);
        assert!(last_json_line("").is_err());
        let e =
            last_json_line("{\"bench\": \"a\", \"value\": \"fast\", \"unit\": \"u\"}").unwrap_err();
        assert!(format!("{e}").contains("numeric `value`"));
        assert!(last_json_line("done: 3 it/s").is_err());
    }

    fn results() -> Vec<BenchResult> {
        vec![
            BenchResult {
                name: "gemm".into(),
                package: "eatc-tensor".into(),
                what: "GEMM ceiling".into(),
                result: last_json_line(
                    "{\"bench\": \"gemm\", \"value\": 41.254, \"unit\": \"GFLOP/s\", \"n\": 512}",
                )
                .map_err(|e| e.to_string()),
                seconds: 3.21,
            },
            BenchResult {
                name: "arm".into(),
                package: "eatc-arm".into(),
                what: "arm rates".into(),
                result: Err("exited with exit status: 101".into()),
                seconds: 1.0,
            },
        ]
    }

    #[test]
    fn run_all_collects_each_last_line_and_survives_a_failure() {
        let dir = temp_dir("bench-run-all");
        let fake = dir.join("cargo.sh");
        // a stand-in for `cargo run … --example <ex>`: args are `run --release -q -p <pkg> --example <ex>`
        std::fs::write(
            &fake,
            "#!/bin/sh\ncase \"$7\" in\n  bench_ok) echo warming up; echo '{\"bench\": \"ok\", \"value\": 2.5, \"unit\": \"steps/s\"}' ;;\n  bench_bad) echo '(fake bench failing on purpose)' >&2; exit 101 ;;\n  *) echo 'no json here' ;;\nesac\n",
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
        let benches: &[Bench] = &[
            ("ok", "p1", "bench_ok", "fine"),
            ("bad", "p2", "bench_bad", "crashes"),
            ("mute", "p3", "bench_mute", "no JSON"),
        ];
        let r = run_all(benches, || Command::new(&fake));
        assert_eq!(r.len(), 3);
        assert_eq!(r[0].result.as_ref().unwrap()["value"], 2.5);
        assert!(
            r[1].result.as_ref().unwrap_err().contains("exited with"),
            "{:?}",
            r[1].result
        );
        assert!(
            r[2].result.as_ref().unwrap_err().contains("not JSON"),
            "{:?}",
            r[2].result
        );
    }

    #[test]
    fn markdown_and_json_summaries() {
        let r = results();
        let md = markdown(&r);
        assert!(
            md.contains("| gemm | 41.254 | GFLOP/s | GEMM ceiling | n=512 |"),
            "{md}"
        );
        assert!(
            md.contains("| arm | — | — | arm rates | FAILED: exited with exit status: 101 |"),
            "{md}"
        );
        let dir = temp_dir("bench-all");
        write(&r, Path::new("."), &dir).unwrap();
        let j: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(j["benches"][0]["result"]["value"], 41.254);
        assert_eq!(j["benches"][1]["error"], "exited with exit status: 101");
        assert!(j["machine"]["cores"].as_u64().unwrap() >= 1);
        assert!(dir.join("summary.md").is_file());
    }
}
