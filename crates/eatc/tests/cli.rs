//! Integration tests of the `eatc` binary.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn eatc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eatc"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the eatc binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eatc-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn envs_lists_the_registered_names() {
    let out = eatc(&["envs"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    for name in [
        "gridworld-hunting",
        "gridworld-scavenging",
        "gridworld-salad",
    ] {
        assert!(s.contains(name), "`eatc envs` does not list {name}:\n{s}");
    }
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 33, "PNG too short");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn render_writes_a_valid_png_with_a_readable_picture() {
    let path = tmp("frame.png");
    let out = eatc(&[
        "render",
        "--env",
        "gridworld-hunting",
        "--seed",
        "3",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bytes = std::fs::read(&path).unwrap();
    let (w, h) = png_size(&bytes);
    assert_eq!(w, 900);
    assert!(h > 600 && h < 1000, "height {h}");
    // a drawn picture compresses worse than a blank one
    assert!(
        bytes.len() > 10_000,
        "PNG of {} bytes looks empty",
        bytes.len()
    );
    assert!(
        bytes.ends_with(&[0xAE, 0x42, 0x60, 0x82]),
        "PNG lacks its IEND chunk"
    );
}

#[test]
fn render_svg_after_some_steps() {
    let path = tmp("frame.svg");
    let out = eatc(&[
        "render",
        "--env",
        "gridworld-scavenging",
        "--split",
        "test",
        "--index",
        "5",
        "--steps",
        "20",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.contains("<svg") && svg.contains("</svg>"));
    assert!(
        svg.contains("gridworld-scavenging"),
        "the caption is in the SVG"
    );
}

#[test]
fn render_gif_animates_every_step_of_all_three_benchmarks() {
    for env in ["gridworld-hunting", "pusher", "arm"] {
        let path = tmp(&format!("episode-{env}.gif"));
        let out = eatc(&[
            "render",
            "--env",
            env,
            "--steps",
            "4",
            "--width",
            "200",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{env}: {}", text(&out.stderr));
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a", "{env}: not a GIF");
        assert_eq!(bytes.last(), Some(&0x3B), "{env}: no GIF trailer");
        let width = u16::from_le_bytes([bytes[6], bytes[7]]);
        assert_eq!(width, 200, "{env}");
        // "wrote FILE (N frames)": the start state and one frame per step
        // (fewer than 4 steps only if the random episode ended early)
        let stdout = text(&out.stdout);
        let n: usize = stdout
            .rsplit_once('(')
            .and_then(|(_, t)| t.split_whitespace().next())
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("{env}: no frame count in {stdout:?}"));
        assert!((2..=5).contains(&n), "{env}: {n} frames");
        // one graphic control extension (the frame delay) per frame
        let gce = bytes
            .windows(3)
            .filter(|w| *w == [0x21u8, 0xF9, 0x04])
            .count();
        assert!(gce >= n, "{env}: {gce} frame headers for {n} frames");
    }
}

#[test]
fn unknown_env_is_an_error_listing_the_known_names() {
    let out = eatc(&["render", "--env", "gridworld-fishing", "--out", "x.png"]);
    assert!(!out.status.success());
    let e = text(&out.stderr);
    assert!(
        e.contains("gridworld-fishing")
            && e.contains("gridworld-hunting")
            && e.contains("gridworld-salad"),
        "{e}"
    );
}

#[test]
fn bad_seed_and_index_are_clear_errors() {
    let out = eatc(&[
        "render",
        "--env",
        "gridworld-salad",
        "--seed",
        "-1",
        "--out",
        "x.png",
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("seed must be an unsigned integer"),
        "{}",
        text(&out.stderr)
    );
    let out = eatc(&[
        "render",
        "--env",
        "gridworld-salad",
        "--split",
        "test",
        "--index",
        "100",
        "--out",
        "x.png",
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("0..=99"),
        "{}",
        text(&out.stderr)
    );
    let out = eatc(&["render", "--env", "gridworld-salad", "--out", "x.jpg"]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains(".png, .svg or .gif"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn play_without_a_terminal_fails_instead_of_hanging() {
    let out = eatc(&["play", "--env", "gridworld-hunting", "--seed", "3"]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("not a TTY"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn help_explains_each_subcommand() {
    let out = eatc(&["--help"]);
    let s = text(&out.stdout);
    for sub in ["envs", "render", "play"] {
        assert!(s.contains(sub), "{s}");
    }
    let out = eatc(&["play", "--help"]);
    assert!(text(&out.stdout).contains("pick"), "{}", text(&out.stdout));
}

/// `eatc train` on `env` with the override `set`: it must fail before any
/// step (no metrics written); its error text.
fn refused_before_training(name: &str, env: &str, set: &str) -> String {
    let out_dir = tmp(name);
    let out = eatc(&[
        "train",
        "--env",
        env,
        "--method",
        "eatc",
        "--preset",
        "small",
        "--set",
        set,
        "--out",
        out_dir.to_str().unwrap(),
        "--force",
    ]);
    assert!(!out.status.success());
    let e = text(&out.stderr);
    assert!(!out_dir.join("metrics.csv").exists(), "{e}");
    e
}

#[test]
fn a_sub_goal_phase_the_env_lacks_is_an_error_before_training() {
    let e = refused_before_training(
        "bad-phases",
        "gridworld-scavenging",
        "trainer.subgoal_phases=[7]",
    );
    assert!(
        e.contains("trainer.subgoal_phases")
            && e.contains("phase 7")
            && e.contains("gridworld-scavenging"),
        "{e}"
    );
}

#[test]
fn a_scripted_generator_on_an_env_without_one_is_an_error_before_training() {
    let e = refused_before_training(
        "no-scripted-adversary",
        "gridworld-salad",
        "trainer.generator_policy=\"scripted\"",
    );
    assert!(
        e.contains("trainer.generator_policy") && e.contains("gridworld-salad"),
        "{e}"
    );
}
