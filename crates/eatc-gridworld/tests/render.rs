//! The scene describes the state and the overlay.

use eatc_core::{EnvParams, Overlay, Perturbable, Perturbation, Render, Shape, Split, TaskRef};
use eatc_gridworld::{eg_index, GridConfig, GridEnv, TaskKind};

fn texts(shapes: &[Shape]) -> Vec<String> {
    shapes
        .iter()
        .filter_map(|s| match s {
            Shape::Text { text, .. } => Some(text.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn scene_has_glyphs_caption_view_and_overlay() {
    let mut env = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
    env.reset_with_seed(
        TaskRef {
            split: Split::Train,
            env: 2,
            task: 0,
        },
        0,
    );
    let mut theta = vec![0.0; env.param_space().flat_dim()];
    env.params(&mut theta);
    // move obstacles until one proposal is accepted and changes θ
    let mut moved = false;
    for code in 1..125 {
        if env.perturb(&[code as f32]) == Perturbation::Accepted {
            let mut now = vec![0.0; theta.len()];
            env.params(&mut now);
            if now != theta {
                moved = true;
                break;
            }
        }
    }
    assert!(moved);
    let _ = eg_index([0, 0, 0]);
    let plain = env.render(&Overlay::default());
    let overlay = Overlay {
        paths: vec![vec![vec![1.0, 1.0], vec![2.0, 1.0], vec![2.0, 3.0]]],
        previous_params: Some(theta),
    };
    let scene = env.render(&overlay);
    let t = texts(&scene.shapes);
    for g in ["W", "M", "D", "T", "S"] {
        assert!(t.iter().any(|x| x == g), "glyph {g} missing: {t:?}");
    }
    assert!(scene.caption.contains("gridworld-hunting"));
    assert!(scene.caption.contains("inventory: nothing"));
    assert!(scene.caption.contains("key steps 0/3"));
    let lines = |sh: &[Shape]| {
        sh.iter()
            .filter(|s| matches!(s, Shape::Line { .. }))
            .count()
    };
    assert_eq!(
        lines(&scene.shapes),
        lines(&plain.shapes) + 1,
        "one polyline per path"
    );
    let outlines = |sh: &[Shape]| {
        sh.iter()
            .filter(|s| matches!(s, Shape::Rect { fill: None, .. }))
            .count()
    };
    assert!(
        outlines(&scene.shapes) > outlines(&plain.shapes),
        "moved obstacles are outlined"
    );
    assert_eq!(scene.bounds, [0.0, 0.0, 14.0, 10.0]);
}
