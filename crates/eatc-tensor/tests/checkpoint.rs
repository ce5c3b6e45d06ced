//! safetensors save/load: round trip, PyTorch layout, and clear errors.

use std::collections::HashMap;

use eatc_tensor::{Activation, Mlp, ParamStore, SaveLayout, TensorError};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

fn actor() -> (ParamStore, Mlp) {
    let mut rng = eatc_tensor::rng_from_seed(5);
    let mut store = ParamStore::new();
    let mlp = Mlp::with_activations(
        &mut store,
        "actor.net",
        &[3, 4, 2],
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    (store, mlp)
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("eatc-tensor-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn save_load_roundtrip_is_bit_exact() {
    let (store, _) = actor();
    let path = tmp("roundtrip.safetensors");
    store.save(&path).unwrap();
    let (mut other, _) = {
        let mut rng = eatc_tensor::rng_from_seed(6);
        let mut s = ParamStore::new();
        let m = Mlp::with_activations(
            &mut s,
            "actor.net",
            &[3, 4, 2],
            Activation::Relu,
            Activation::Identity,
            &mut rng,
        );
        (s, m)
    };
    assert_ne!(
        other.value(other.ids().next().unwrap()),
        store.value(store.ids().next().unwrap())
    );
    other.load(&path).unwrap();
    for id in store.ids() {
        let a: Vec<u32> = store.value(id).iter().map(|v| v.to_bits()).collect();
        let b: Vec<u32> = other.value(id).iter().map(|v| v.to_bits()).collect();
        assert_eq!(a, b, "{}", store.name(id));
    }
}

#[test]
fn file_uses_pytorch_names_and_layout() {
    let (store, mlp) = actor();
    let bytes = store.to_safetensors_bytes().unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut names = st.names();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "actor.net.0.bias",
            "actor.net.0.weight",
            "actor.net.2.bias",
            "actor.net.2.weight"
        ]
    );
    let w = st.tensor("actor.net.0.weight").unwrap();
    assert_eq!(w.shape(), &[4, 3]); // [out_features, in_features]
    assert_eq!(st.tensor("actor.net.0.bias").unwrap().shape(), &[4]);
    let file: Vec<f32> = w
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let inner = store.value(mlp.layers()[0].weight); // [in, out]
    for o in 0..4 {
        for i in 0..3 {
            assert_eq!(file[o * 3 + i], inner[i * 4 + o]);
        }
    }
}

fn write_tensors(path: &std::path::Path, tensors: &[(&str, Dtype, Vec<usize>, Vec<u8>)]) {
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, d, s, b)| (n.to_string(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    safetensors::serialize_to_file(views, None::<HashMap<String, String>>, path).unwrap();
}

fn f32_bytes(n: usize) -> Vec<u8> {
    (0..n).flat_map(|i| (i as f32).to_le_bytes()).collect()
}

#[test]
fn missing_extra_misshaped_and_wrong_dtype_are_named() {
    let (mut store, _) = actor();
    let good: Vec<(&str, Dtype, Vec<usize>, Vec<u8>)> = vec![
        ("actor.net.0.weight", Dtype::F32, vec![4, 3], f32_bytes(12)),
        ("actor.net.0.bias", Dtype::F32, vec![4], f32_bytes(4)),
        ("actor.net.2.weight", Dtype::F32, vec![2, 4], f32_bytes(8)),
        ("actor.net.2.bias", Dtype::F32, vec![2], f32_bytes(2)),
    ];
    let before: Vec<f32> = store.value(store.ids().next().unwrap()).to_vec();

    let p = tmp("missing.safetensors");
    write_tensors(&p, &good[..3]);
    match store.load(&p) {
        Err(TensorError::MissingTensor { name, .. }) => assert_eq!(name, "actor.net.2.bias"),
        other => panic!("{other:?}"),
    }

    let p = tmp("extra.safetensors");
    let mut extra = good.clone();
    extra.push(("actor.net.4.weight", Dtype::F32, vec![1], f32_bytes(1)));
    write_tensors(&p, &extra);
    match store.load(&p) {
        Err(e @ TensorError::UnexpectedTensor { .. }) => {
            assert!(e.to_string().contains("actor.net.4.weight"), "{e}")
        }
        other => panic!("{other:?}"),
    }

    let p = tmp("shape.safetensors");
    let mut shape = good.clone();
    shape[0] = ("actor.net.0.weight", Dtype::F32, vec![3, 4], f32_bytes(12));
    write_tensors(&p, &shape);
    match store.load(&p) {
        Err(TensorError::ShapeMismatch {
            name,
            expected,
            found,
            ..
        }) => {
            assert_eq!(name, "actor.net.0.weight");
            assert_eq!((expected, found), (vec![4, 3], vec![3, 4]));
        }
        other => panic!("{other:?}"),
    }

    let p = tmp("dtype.safetensors");
    let mut dtype = good.clone();
    dtype[1] = ("actor.net.0.bias", Dtype::F64, vec![4], vec![0u8; 32]);
    write_tensors(&p, &dtype);
    match store.load(&p) {
        Err(TensorError::DtypeMismatch { name, .. }) => assert_eq!(name, "actor.net.0.bias"),
        other => panic!("{other:?}"),
    }
    // Failed loads change nothing.
    assert_eq!(store.value(store.ids().next().unwrap()), before.as_slice());

    let p = tmp("good.safetensors");
    write_tensors(&p, &good);
    store.load(&p).unwrap();
    // File [out, in] = 0..12 row-major; inner [in, out] is its transpose.
    let w = store.value(store.id("actor.net.0.weight").unwrap());
    assert_eq!(w[1], 3.0); // inner (i=0, o=1) = file (o=1, i=0) = 3
}

#[test]
fn truncated_and_corrupt_files_are_errors() {
    let (mut store, _) = actor();
    let bytes = store.to_safetensors_bytes().unwrap();
    for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        let p = tmp(&format!("cut{cut}.safetensors"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        match store.load(&p) {
            Err(e @ TensorError::Format { .. }) => {
                assert!(e.to_string().contains(&format!("cut{cut}")), "{e}")
            }
            other => panic!("cut {cut}: {other:?}"),
        }
    }
    let mut garbage = bytes.clone();
    for b in garbage.iter_mut().skip(8).take(16) {
        *b = 0xff;
    }
    assert!(matches!(
        store.load_safetensors_bytes(&garbage, "garbage"),
        Err(TensorError::Format { .. })
    ));
    match store.load(tmp("does-not-exist.safetensors")) {
        Err(TensorError::Io { path, .. }) => assert!(path.ends_with("does-not-exist.safetensors")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn scalar_parameters_save_as_vectors() {
    let mut store = ParamStore::new();
    store.add("log_alpha", 1, 1, SaveLayout::Vector, &[0.25]);
    let bytes = store.to_safetensors_bytes().unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    assert_eq!(st.tensor("log_alpha").unwrap().shape(), &[1]);
    let mut other = ParamStore::new();
    let id = other.add_zeros("log_alpha", 1, 1, SaveLayout::Vector);
    other.load_safetensors_bytes(&bytes, "mem").unwrap();
    assert_eq!(other.value(id), &[0.25]);
}
