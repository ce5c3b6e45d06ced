//! Independent networks train on two threads at once, and one-thread
//! training is deterministic run to run.

use eatc_tensor::{Activation, Adam, AdamConfig, Graph, Mlp, ParamStore, Threads};

struct Critic {
    store: ParamStore,
    net: Mlp,
    adam: Adam,
    graph: Graph,
}

impl Critic {
    fn new(seed: u64) -> Self {
        let mut rng = eatc_tensor::rng_from_seed(seed);
        let mut store = ParamStore::new();
        let net = Mlp::with_activations(
            &mut store,
            "qf.net",
            &[8, 32, 32, 1],
            Activation::Relu,
            Activation::Identity,
            &mut rng,
        );
        let adam = Adam::new(&store, AdamConfig::with_lr(1e-3));
        Critic {
            store,
            net,
            adam,
            graph: Graph::new(Threads::Single),
        }
    }

    fn train(&mut self, steps: usize) -> Vec<u32> {
        let x: Vec<f32> = (0..64 * 8)
            .map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0)
            .collect();
        let y: Vec<f32> = (0..64).map(|i| (x[i * 8] * 3.0).sin()).collect();
        let mut losses = Vec::new();
        for _ in 0..steps {
            let g = &mut self.graph;
            g.clear();
            let xv = g.constant(&x, 64, 8);
            let yv = g.constant(&y, 64, 1);
            let q = self.net.forward(g, &self.store, xv);
            let l = g.mse_loss(q, yv);
            losses.push(g.scalar(l).to_bits());
            self.store.zero_grad();
            g.backward(l, &mut self.store);
            self.adam.step(&mut self.store);
        }
        losses
    }
}

#[test]
fn two_critics_on_two_threads_match_sequential_training() {
    let mut a = Critic::new(1);
    let mut b = Critic::new(2);
    let (la, lb) = rayon::join(|| a.train(50), || b.train(50));
    let (sa, sb) = std::thread::scope(|s| {
        let ha = s.spawn(|| Critic::new(1).train(50));
        let hb = s.spawn(|| Critic::new(2).train(50));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    let qa = Critic::new(1).train(50);
    let qb = Critic::new(2).train(50);
    assert_eq!(la, qa);
    assert_eq!(lb, qb);
    assert_eq!(sa, qa);
    assert_eq!(sb, qb);
    // And the critics did learn.
    assert!(f32::from_bits(qa[49]) < 0.5 * f32::from_bits(qa[0]));
}

#[test]
fn single_thread_training_is_deterministic() {
    let a = Critic::new(9).train(30);
    let b = Critic::new(9).train(30);
    assert_eq!(a, b);
}
