//! Property tests over random seeds and action sequences (proptest).

use eatc_core::{rng_from_seed, Env, GoalEnv, Perturbable, Perturbation, Split, TaskRef};
use eatc_gridworld::{
    recipe, Action, Cell, Dir, GridConfig, GridEnv, GridState, Pos, TaskKind, OBS_DIM, SIZE,
    VIEW_CHANNELS,
};
use proptest::prelude::*;
use std::sync::OnceLock;

/// One suite per task, built once (construction generates 600 start states).
fn envs() -> &'static [GridEnv; 3] {
    static ENVS: OnceLock<[GridEnv; 3]> = OnceLock::new();
    ENVS.get_or_init(|| TaskKind::ALL.map(|k| GridEnv::new(k, GridConfig::default()).unwrap()))
}

fn task_of(split: u8, idx: usize) -> TaskRef {
    let split = match split % 3 {
        0 => Split::Train,
        1 => Split::HeldOutEnv,
        _ => Split::HeldOutTask,
    };
    let n = if split == Split::HeldOutEnv { 100 } else { 250 };
    TaskRef {
        split,
        env: idx % n,
        task: 0,
    }
}

/// Counts of every cell kind on the grid plus the carried object.
fn counts(s: &GridState) -> [i32; 14] {
    let mut c = [0; 14];
    for cell in s.grid() {
        c[*cell as usize] += 1;
    }
    if s.inventory() != Cell::Empty {
        c[s.inventory() as usize] += 1;
    }
    c[0] = 0;
    c
}

/// Independent BFS: every needed object has a walkable neighbour reachable by the agent.
fn feasible(env: &GridEnv) -> bool {
    let s = env.state();
    let needed: &[Cell] = match env.kind() {
        TaskKind::Hunting => &[Cell::Wood, Cell::Metal, Cell::Axe, Cell::Deer],
        TaskKind::Scavenging => &[Cell::Food],
        TaskKind::Salad => &[Cell::Lettuce, Cell::Tomato, Cell::Salad, Cell::Plate],
    };
    let walk = |p: Pos| matches!(s.cell(p), Cell::Empty | Cell::Deer | Cell::Predator);
    let mut seen = [false; SIZE * SIZE];
    let mut stack = vec![s.agent()];
    seen[s.agent().index()] = true;
    while let Some(p) = stack.pop() {
        for d in Dir::ALL {
            if let Some(n) = p.step(d) {
                if !seen[n.index()] && walk(n) {
                    seen[n.index()] = true;
                    stack.push(n);
                }
            }
        }
    }
    (0..SIZE * SIZE).map(Pos::from_index).all(|p| {
        !needed.contains(&s.cell(p))
            || Dir::ALL
                .iter()
                .any(|d| p.step(*d).is_some_and(|n| seen[n.index()]))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn agent_never_enters_an_occupied_cell_and_objects_follow_the_recipes(
        kind in 0usize..3, split in 0u8..3, idx in 0usize..250, seed in any::<u64>(),
        actions in proptest::collection::vec(0usize..6, 1..300),
    ) {
        let mut env = envs()[kind].clone();
        let mut rng = rng_from_seed(seed);
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(task_of(split, idx), &mut rng, &mut obs);
        for a in actions {
            let before = env.state().clone();
            let out = env.step(&[a as f32], &mut rng, &mut obs);
            let s = env.state();
            prop_assert_eq!(s.cell(s.agent()), Cell::Empty, "agent on an occupied cell");
            prop_assert!(s.agent().interior());
            prop_assert!(s.agent().manhattan(before.agent()) <= 1);
            let (c0, c1) = (counts(&before), counts(s));
            let diff: Vec<i32> = c0.iter().zip(&c1).map(|(a, b)| b - a).collect();
            let mut allowed = vec![vec![0; 14]];
            let mut eat = vec![0; 14];
            eat[Cell::Food as usize] = -1;
            allowed.push(eat);
            for x in Cell::ALL {
                for y in Cell::ALL {
                    if let Some(r) = recipe(x, y) {
                        let mut d = vec![0; 14];
                        d[x as usize] -= 1;
                        d[y as usize] -= 1;
                        d[r as usize] += 1;
                        allowed.push(d);
                    }
                }
            }
            prop_assert!(allowed.contains(&diff), "object counts changed by {:?}", diff);
            prop_assert!(env.phase() <= env.phases());
            if out.terminated || out.truncated {
                break;
            }
        }
    }

    #[test]
    fn view_is_the_5x5_neighbourhood(
        kind in 0usize..3, split in 0u8..3, idx in 0usize..250, seed in any::<u64>(),
        actions in proptest::collection::vec(0usize..6, 0..60),
    ) {
        let mut env = envs()[kind].clone();
        let mut rng = rng_from_seed(seed);
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(task_of(split, idx), &mut rng, &mut obs);
        for a in actions {
            if env.step(&[a as f32], &mut rng, &mut obs).terminated { break; }
        }
        let s = env.state();
        for r in 0..5i32 {
            for c in 0..5i32 {
                let (x, y) = (s.agent().x as i32 + c - 2, s.agent().y as i32 + 2 - r);
                let inside = (0..SIZE as i32).contains(&x) && (0..SIZE as i32).contains(&y);
                let want = if inside { s.cell(Pos::new(x as u8, y as u8)) } else { Cell::Wall };
                let cell = &obs[((r * 5 + c) as usize) * VIEW_CHANNELS..][..VIEW_CHANNELS];
                for (ch, v) in cell.iter().enumerate() {
                    let expect = want.channel() == Some(ch);
                    prop_assert_eq!(*v, if expect { 1.0 } else { 0.0 }, "view cell ({}, {})", r, c);
                }
            }
        }
        let tail = &obs[5 * 5 * VIEW_CHANNELS..];
        prop_assert_eq!(tail.iter().sum::<f32>(), 3.0);
        prop_assert_eq!(tail[5 + s.facing() as usize], 1.0);
        prop_assert_eq!(tail[9 + s.phase().min(3)], 1.0);
    }

    /// The generator keeps no move that fails the feasibility check, so it
    /// never turns a state that passes the check into one that fails it. The
    /// agent itself can fail the check (placing an object in the only gap of
    /// a wall); the placed object is then next to it and can be picked up
    /// again, and until then only moves that reopen a path are kept.
    #[test]
    fn eg_moves_at_most_one_cell_and_never_makes_a_feasible_state_infeasible(
        kind in 0usize..3, idx in 0usize..250, seed in any::<u64>(),
        codes in proptest::collection::vec(0usize..125, 1..80),
        actions in proptest::collection::vec(0usize..6, 80),
    ) {
        let mut env = envs()[kind].clone();
        let mut rng = rng_from_seed(seed);
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(task_of(0, idx), &mut rng, &mut obs);
        for (code, a) in codes.iter().zip(&actions) {
            let before: Vec<Pos> = env.state().obstacles().to_vec();
            let was_feasible = feasible(&env);
            let result = env.perturb(&[*code as f32]);
            let after = env.state().obstacles();
            for (p, q) in before.iter().zip(after) {
                prop_assert!(p.manhattan(*q) <= 1, "obstacle moved from {:?} to {:?}", p, q);
                prop_assert!(matches!(env.state().cell(*q), Cell::Tree | Cell::Stone));
            }
            if result == Perturbation::RevertedInfeasible {
                prop_assert_eq!(&before[..], after);
            }
            let moved = before[..] != after[..];
            prop_assert!(!moved || feasible(&env), "a move was kept that fails the check");
            prop_assert!(!was_feasible || feasible(&env), "the generator made a feasible state infeasible");
            if env.step(&[*a as f32], &mut rng, &mut obs).terminated { break; }
        }
    }

    #[test]
    fn same_seed_same_trajectory(
        kind in 0usize..3, split in 0u8..3, idx in 0usize..250, seed in any::<u64>(),
    ) {
        let run = || {
            let mut env = envs()[kind].clone();
            let mut rng = rng_from_seed(seed);
            let mut obs = vec![0.0; OBS_DIM];
            env.reset(task_of(split, idx), &mut rng, &mut obs);
            let mut trace = obs.clone();
            for _ in 0..200 {
                let a = rand::Rng::random_range(&mut rng, 0..6usize);
                let out = env.step(&[a as f32], &mut rng, &mut obs);
                trace.extend_from_slice(&obs);
                trace.push(out.reward);
                if out.terminated || out.truncated { break; }
            }
            (trace, env.state().clone())
        };
        let (t1, s1) = run();
        let (t2, s2) = run();
        prop_assert_eq!(t1, t2);
        prop_assert_eq!(s1, s2);
    }
}

#[test]
fn different_suite_seeds_give_different_layouts() {
    let a = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
    let b = GridEnv::new(
        TaskKind::Hunting,
        GridConfig {
            seed: 1,
            ..GridConfig::default()
        },
    )
    .unwrap();
    let mut a = a;
    let mut b = b;
    let t = TaskRef {
        split: Split::Train,
        env: 0,
        task: 0,
    };
    a.reset_with_seed(t, 0);
    b.reset_with_seed(t, 0);
    assert_ne!(a.state().grid(), b.state().grid());
}

#[test]
fn heldout_task_shares_the_training_layout_but_not_the_task() {
    let mut env = GridEnv::new(TaskKind::Salad, GridConfig::default()).unwrap();
    let mut differ = 0;
    for e in 0..20 {
        env.reset_with_seed(
            TaskRef {
                split: Split::Train,
                env: e,
                task: 0,
            },
            0,
        );
        let train = env.state().clone();
        env.reset_with_seed(
            TaskRef {
                split: Split::HeldOutTask,
                env: e,
                task: 0,
            },
            0,
        );
        let held = env.state();
        assert_eq!(train.obstacles(), held.obstacles());
        let walls = |s: &GridState| {
            s.grid()
                .iter()
                .map(|c| *c == Cell::Wall)
                .collect::<Vec<_>>()
        };
        assert_eq!(walls(&train), walls(held));
        differ += usize::from(train.start() != held.start() || train.targets() != held.targets());
    }
    assert!(
        differ >= 18,
        "held-out tasks should differ from the training tasks"
    );
}

#[test]
fn config_errors_name_the_field() {
    let e = GridEnv::new(
        TaskKind::Hunting,
        GridConfig {
            horizon: 0,
            ..GridConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("horizon"), "{e}");
    let e = GridEnv::new(
        TaskKind::Hunting,
        GridConfig {
            deer_move_prob: 1.5,
            ..GridConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("deer_move_prob"), "{e}");
    let e: Result<GridConfig, _> = serde_json::from_str(r#"{"horizn": 5}"#);
    assert!(e.unwrap_err().to_string().contains("horizn"));
    let c: GridConfig = serde_json::from_str(r#"{"seed": 5}"#).unwrap();
    assert_eq!(
        c,
        GridConfig {
            seed: 5,
            ..GridConfig::default()
        }
    );
}

#[test]
fn task_names_round_trip() {
    for k in TaskKind::ALL {
        assert_eq!(k.env_name().parse::<TaskKind>().unwrap(), k);
    }
    let e = "gridworld-fishing".parse::<TaskKind>().unwrap_err();
    assert!(e.to_string().contains("gridworld-salad"));
    let _ = Action::ALL;
}

#[test]
fn restore_reproduces_the_animals_moves() {
    for kind in [TaskKind::Hunting, TaskKind::Scavenging] {
        let mut env = GridEnv::new(kind, GridConfig::default()).unwrap();
        let mut rng = rng_from_seed(5);
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(
            TaskRef {
                split: Split::Train,
                env: 9,
                task: 0,
            },
            &mut rng,
            &mut obs,
        );
        // no-op actions: only the animals move
        let wait = Action::Place.to_f32();
        for _ in 0..5 {
            env.step(&wait, &mut rng, &mut obs);
        }
        let saved = eatc_core::Restore::save_state(&env);
        let trace = |env: &mut GridEnv, rng: &mut eatc_core::Rng| {
            let mut obs = vec![0.0; OBS_DIM];
            (0..60)
                .map(|_| {
                    env.step(&wait, rng, &mut obs);
                    (
                        env.state().deer(),
                        env.state().predator(),
                        env.state().status(),
                    )
                })
                .collect::<Vec<_>>()
        };
        let first = trace(&mut env, &mut rng.clone());
        eatc_core::Restore::restore_state(&mut env, &saved);
        // a different caller RNG must not matter: the animals use the state's RNG
        let second = trace(&mut env, &mut rng_from_seed(12345));
        assert_eq!(first, second, "{kind}");
        let moved = first
            .windows(2)
            .any(|w| w[0].0 != w[1].0 || w[0].1 != w[1].1);
        assert!(moved, "{kind}: the animal should move within 60 steps");
    }
}
