//! Layers: initialisation, naming, inference path.

use eatc_tensor::{Activation, Graph, InferBuffers, Mlp, ParamStore, Threads};

#[test]
fn pytorch_default_init_bounds_and_names() {
    let mut rng = eatc_tensor::rng_from_seed(3);
    let mut store = ParamStore::new();
    let mlp = Mlp::new(
        &mut store,
        "actor.net",
        &[100, 50, 50, 4],
        &[Activation::Relu, Activation::Identity, Activation::Tanh],
        &mut rng,
    );
    let names: Vec<&str> = store.ids().map(|id| store.name(id)).collect();
    // Sequential(Linear, ReLU, Linear, Linear, Tanh): indices 0, 2, 3.
    assert_eq!(
        names,
        [
            "actor.net.0.weight",
            "actor.net.0.bias",
            "actor.net.2.weight",
            "actor.net.2.bias",
            "actor.net.3.weight",
            "actor.net.3.bias"
        ]
    );
    for (layer, fan_in) in mlp.layers().iter().zip([100.0f32, 50.0, 50.0]) {
        let bound = 1.0 / fan_in.sqrt();
        for id in [layer.weight, layer.bias] {
            let v = store.value(id);
            assert!(v.iter().all(|x| x.abs() <= bound));
            // Uniform on [-b, b]: the spread reaches near the bound and the
            // mean is near zero.
            let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            assert!(max > 0.8 * bound, "{}", store.name(id));
        }
        let w = store.value(layer.weight);
        let mean: f32 = w.iter().sum::<f32>() / w.len() as f32;
        assert!(mean.abs() < 0.1 * bound);
        let var: f32 = w.iter().map(|x| x * x).sum::<f32>() / w.len() as f32;
        assert!((var - bound * bound / 3.0).abs() < 0.15 * bound * bound / 3.0);
    }
    assert_eq!(store.shape(mlp.layers()[0].weight), (100, 50)); // [in, out] inside
    assert_eq!(mlp.in_features(), 100);
    assert_eq!(mlp.out_features(), 4);
    assert_eq!(mlp.forward_macs(2), 2 * (100 * 50 + 50 * 50 + 50 * 4));
}

#[test]
fn inference_matches_the_graph_forward() {
    let mut rng = eatc_tensor::rng_from_seed(4);
    let mut store = ParamStore::new();
    for depth in [1usize, 2, 3] {
        let mut sizes = vec![5];
        sizes.extend(std::iter::repeat_n(8, depth - 1));
        sizes.push(3);
        let mlp = Mlp::with_activations(
            &mut store,
            &format!("m{depth}"),
            &sizes,
            Activation::Relu,
            Activation::Tanh,
            &mut rng,
        );
        let x: Vec<f32> = (0..4 * 5).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut g = Graph::new(Threads::Single);
        let xv = g.constant(&x, 4, 5);
        let y = mlp.forward(&mut g, &store, xv);
        let mut bufs = InferBuffers::default();
        let out = mlp.infer(&store, &x, 4, &mut bufs).to_vec();
        assert_eq!(out, g.value(y), "depth {depth}");
        // Batch 1 reuses the same buffers.
        let one = mlp.infer(&store, &x[..5], 1, &mut bufs).to_vec();
        assert_eq!(one, &g.value(y)[..3]);
    }
}
