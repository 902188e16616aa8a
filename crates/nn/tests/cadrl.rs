//! CADRL: against an independent f64 reference (`V = min_i mlp(x_i)`), finite-difference
//! gradients, the min-over-humans rule, checkpoints.

mod common;

use common::*;
use herd_nn::{
    Cadrl, CadrlConfig, CadrlGrads, NnError, Sarl, SarlConfig, Sgd, ValueNet, Workspace,
};

fn reference(p: &Params, input: &[f32], b: usize, n: usize) -> Vec<f64> {
    (0..b)
        .map(|s| {
            (0..n)
                .map(|i| {
                    let x: Vec<f64> = input[(s * n + i) * 13..(s * n + i + 1) * 13]
                        .iter()
                        .map(|&v| v as f64)
                        .collect();
                    mlp4(p, "value_network", &x)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

#[test]
fn parameter_count_and_names() {
    let m = Cadrl::new(&CadrlConfig::default(), 0);
    assert_eq!(m.num_params(), 27_401);
    assert_eq!(ValueNet::num_params(&m), 27_401);
    let total: usize = tensors(&m)
        .iter()
        .map(|(_, s, v)| {
            assert_eq!(s.iter().product::<usize>(), v.len());
            v.len()
        })
        .sum();
    assert_eq!(total, 27_401);
    assert_eq!(
        Cadrl::tensor_names(),
        [
            "value_network.0.weight",
            "value_network.0.bias",
            "value_network.2.weight",
            "value_network.2.bias",
            "value_network.4.weight",
            "value_network.4.bias",
            "value_network.6.weight",
            "value_network.6.bias",
        ]
    );
    assert_eq!(
        m.tensor_shape("value_network.0.weight"),
        Some(vec![150, 13])
    );
    assert_eq!(m.tensor_shape("value_network.6.weight"), Some(vec![1, 100]));
    assert_eq!(m.tensor_shape("value_network.1.weight"), None);
    assert_eq!((m.kind(), m.row_dim()), ("cadrl", 13));
}

#[test]
fn init_is_pytorch_like_and_seeded() {
    let a = Cadrl::new(&CadrlConfig::default(), 42);
    let b = Cadrl::new(&CadrlConfig::default(), 42);
    let c = Cadrl::new(&CadrlConfig::default(), 43);
    assert_eq!(a, b);
    assert_eq!(a.to_bytes(), b.to_bytes());
    assert_ne!(a.to_bytes(), c.to_bytes());
    for n in Cadrl::tensor_names() {
        let layer = n.rsplit_once('.').unwrap().0;
        let fan_in = a.tensor_shape(&format!("{layer}.weight")).unwrap()[1];
        let bound = 1.0 / (fan_in as f32).sqrt();
        let t = a.tensor(&n).unwrap();
        assert!(t.iter().all(|x| x.abs() <= bound), "{n}");
        if t.len() > 50 {
            let max = t.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            assert!(max > 0.8 * bound, "{n} spans the range");
        }
    }
}

#[test]
fn forward_matches_f64_reference() {
    let m = Cadrl::new(&CadrlConfig::default(), 7);
    let p = params_of(&m);
    let mut ws = Workspace::new();
    for &(b, n) in &[(1, 1), (1, 5), (3, 7), (81, 5), (100, 5), (4, 1)] {
        let x = batch(b, n, 13, 100 + b as u64 * 31 + n as u64);
        let mut out = vec![0.0; b];
        m.forward(&x, b, n, &mut ws, &mut out);
        for (o, r) in out.iter().zip(reference(&p, &x, b, n)) {
            assert!(
                (*o as f64 - r).abs() <= 1e-5 * (1.0 + r.abs()),
                "b={b} n={n}: {o} vs {r}"
            );
        }
    }
}

/// `V` of a sample is bit-for-bit the smallest of its rows' single-human values, and its
/// gradient is exactly that of the argmin row alone.
#[test]
fn value_is_min_over_humans_and_gradient_goes_to_the_argmin() {
    let m = Cadrl::new(&CadrlConfig::default(), 8);
    let (b, n) = (6, 5);
    let x = batch(b, n, 13, 9);
    let mut ws = Workspace::new();
    let mut v = vec![0.0; b];
    m.forward(&x, b, n, &mut ws, &mut v);
    let mut rows = vec![0.0; b * n];
    m.forward(&x, b * n, 1, &mut ws, &mut rows);
    let mut argmin = Vec::new();
    for s in 0..b {
        let r = &rows[s * n..(s + 1) * n];
        let (i, min) = r.iter().enumerate().fold(
            (0, r[0]),
            |(bi, bv), (i, &x)| if x < bv { (i, x) } else { (bi, bv) },
        );
        assert_eq!(v[s].to_bits(), min.to_bits(), "sample {s}");
        argmin.push(s * n + i);
    }
    assert!(
        argmin.iter().any(|&r| r % n != 0),
        "some argmin is not row 0"
    );

    let y = targets(b, 10);
    let mut g = CadrlGrads::zeros(&m);
    let loss = m.gradients(&x, b, n, &y, &mut ws, &mut g);
    let sel: Vec<f32> = argmin
        .iter()
        .flat_map(|&r| x[r * 13..(r + 1) * 13].iter().copied())
        .collect();
    let mut g1 = CadrlGrads::zeros(&m);
    let loss1 = m.gradients(&sel, b, 1, &y, &mut ws, &mut g1);
    assert_eq!(loss.to_bits(), loss1.to_bits());
    assert_eq!(g, g1);

    // Ties: the first minimum gets all the gradient. With feature 12's weights zeroed, two
    // rows differing only there tie exactly, but their gradients of `value_network.0.weight`
    // (which multiply feature 12) differ.
    let mut mt = m.clone();
    let mut w0 = mt.tensor("value_network.0.weight").unwrap();
    for o in 0..150 {
        w0[o * 13 + 12] = 0.0;
    }
    assert!(mt.set_tensor("value_network.0.weight", &w0));
    let mut first = x[..13].to_vec();
    first[12] = 1.5;
    let mut second = first.clone();
    second[12] = -0.5;
    let tie: Vec<f32> = first.iter().chain(&second).copied().collect();
    let grads_of = |input: &[f32], n: usize, ws: &mut Workspace| {
        let mut g = CadrlGrads::zeros(&mt);
        mt.gradients(input, 1, n, &y[..1], ws, &mut g);
        g
    };
    let gt = grads_of(&tie, 2, &mut ws);
    assert_eq!(gt, grads_of(&first, 1, &mut ws));
    assert_ne!(gt, grads_of(&second, 1, &mut ws));
}

#[test]
fn gradient_check_all_tensors() {
    let m = Cadrl::new(&CadrlConfig::default(), 11);
    let (b, n) = (4, 3);
    let x = batch(b, n, 13, 5);
    let y = targets(b, 6);
    let mut ws = Workspace::new();
    let mut g = CadrlGrads::zeros(&m);
    let loss = m.gradients(&x, b, n, &y, &mut ws, &mut g);
    let p0 = params_of(&m);
    let ref_loss = |p: &Params| mse(&reference(p, &x, b, n), &y);
    let rl = ref_loss(&p0);
    assert!(
        (loss as f64 - rl).abs() <= 1e-5 * (1.0 + rl),
        "loss {loss} vs {rl}"
    );
    let worst = check_gradients(
        &p0,
        &Cadrl::tensor_names(),
        |n| g.tensor(n).unwrap(),
        ref_loss,
    );
    eprintln!("worst relative gradient error {worst:e}");
}

/// Two steps through the public API equal the torch.optim.SGD formulas (bit-exact).
#[test]
fn sgd_two_steps_match_formula() {
    let mut m = Cadrl::new(&CadrlConfig::default(), 13);
    let (b, n) = (4, 3);
    let x = batch(b, n, 13, 14);
    let y = targets(b, 15);
    let (lr, mom) = (0.01f32, 0.9f32);
    let mut opt = Sgd::new(lr, mom);
    let mut ws = Workspace::new();
    let p0 = m.clone();
    let mut g1 = CadrlGrads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g1);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    let p1 = m.clone();
    let mut g2 = CadrlGrads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g2);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    for name in Cadrl::tensor_names() {
        let (w0, w1, w2) = (
            p0.tensor(&name).unwrap(),
            p1.tensor(&name).unwrap(),
            m.tensor(&name).unwrap(),
        );
        let (a, c) = (g1.tensor(&name).unwrap(), g2.tensor(&name).unwrap());
        let buf = m.momentum_buffer(&opt, &name).unwrap();
        for i in 0..w0.len() {
            assert_eq!(w1[i], w0[i] - lr * a[i], "{name}[{i}] step 1");
            let buf2 = mom * a[i] + c[i];
            assert_eq!(w2[i], w1[i] - lr * buf2, "{name}[{i}] step 2");
            assert_eq!(buf[i], buf2);
        }
    }
    assert_eq!(opt.steps(), 2);
}

#[test]
fn training_reduces_loss() {
    let mut m = Cadrl::new(&CadrlConfig::default(), 21);
    let (b, n) = (16, 5);
    let x = batch(b, n, 13, 22);
    let y = targets(b, 23);
    let mut opt = Sgd::new(0.01, 0.9);
    let mut ws = Workspace::new();
    let first = m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    let mut last = first;
    for _ in 0..100 {
        last = m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    }
    assert!(last < 0.5 * first, "loss {first} -> {last}");
}

#[test]
fn forward_of_a_sample_does_not_depend_on_its_batch() {
    let m = Cadrl::new(&CadrlConfig::default(), 81);
    let x = batch(100, 5, 13, 82);
    assert_batch_independent(&m, &x, 100, 5);
}

#[test]
fn all_kernel_paths_bit_identical_end_to_end() {
    assert_same_bits_on_every_path(|| Box::new(Cadrl::new(&CadrlConfig::default(), 71)));
}

#[test]
fn safetensors_round_trip_bit_exact() {
    let d = tmpdir("cadrl-rt");
    assert_checkpoint_round_trip(
        Cadrl::new(&CadrlConfig::default(), 41),
        |p| Cadrl::load_safetensors(p).unwrap(),
        &d,
    );
    // The config is in the metadata: a non-default size round-trips.
    let small = Cadrl::new(
        &CadrlConfig {
            input_dim: 9,
            mlp_dims: [20, 10, 5],
        },
        3,
    );
    assert_eq!(Cadrl::from_bytes(&small.to_bytes(), "mem").unwrap(), small);
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn corrupt_and_other_kind_files_give_clear_errors() {
    let m = Cadrl::new(&CadrlConfig::default(), 51);
    let t = tensors(&m);
    let bytes = m.to_bytes();

    // A PyTorch state_dict without metadata loads, sizes inferred.
    assert_eq!(Cadrl::from_bytes(&plain_file(&t), "plain").unwrap(), m);

    // Another kind of network, with or without metadata.
    let sarl = Sarl::new(&SarlConfig::default(), 1);
    let msg = err_text(Cadrl::from_bytes(&sarl.to_bytes(), "sarl.safetensors"));
    assert!(
        msg.contains("sarl.safetensors") && msg.contains("`sarl`") && msg.contains("`cadrl`"),
        "{msg}"
    );
    assert!(matches!(
        Cadrl::from_bytes(&plain_file(&tensors(&sarl)), "x"),
        Err(NnError::WrongKind {
            expected: "cadrl",
            found: "sarl",
            ..
        })
    ));
    let msg = err_text(Sarl::from_bytes(&bytes, "cadrl.safetensors"));
    assert!(
        msg.contains("holds a `cadrl` network, not a `sarl` network"),
        "{msg}"
    );
    // An optimiser file of another kind.
    let mut opt = Sgd::new(0.01, 0.9);
    let mut sarl = sarl;
    sarl.train_step(
        &batch(2, 2, 13, 1),
        2,
        2,
        &[0.0, 1.0],
        &mut opt,
        &mut Workspace::new(),
    );
    let msg = err_text(m.optimizer_from_bytes(&opt.to_bytes(&sarl), "sgd.safetensors"));
    assert!(
        msg.contains("sgd.safetensors") && msg.contains("`sarl`"),
        "{msg}"
    );

    // Truncated data names a tensor.
    let msg = err_text(Cadrl::from_bytes(&bytes[..bytes.len() - 10], "trunc"));
    assert!(
        msg.contains("trunc") && msg.contains("truncated") && msg.contains("`value_network."),
        "{msg}"
    );
    // Wrong shape.
    let mut bad = t.clone();
    bad[2] = (
        "value_network.2.weight".into(),
        vec![100, 149],
        bad[2].2[..14900].to_vec(),
    );
    let msg = err_text(Cadrl::from_bytes(&plain_file(&bad), "shape"));
    assert!(
        msg.contains("`value_network.2.weight`")
            && msg.contains("[100, 149]")
            && msg.contains("[100, 150]"),
        "{msg}"
    );
    // NaN.
    let mut bad = t.clone();
    bad[5].2[7] = f32::NAN;
    let msg = err_text(Cadrl::from_bytes(&plain_file(&bad), "nan"));
    assert!(
        msg.contains("`value_network.4.bias`") && msg.contains("non-finite"),
        "{msg}"
    );
    // Missing tensor.
    let bad: Vec<_> = t
        .iter()
        .filter(|(n, _, _)| n != "value_network.6.bias")
        .cloned()
        .collect();
    let msg = err_text(Cadrl::from_bytes(&plain_file(&bad), "missing"));
    assert!(
        msg.contains("missing") && msg.contains("`value_network.6.bias`"),
        "{msg}"
    );
    // Bad metadata.
    let mut meta = bytes.clone();
    let at = meta.windows(8).position(|w| w == b"mlp_dims").unwrap();
    meta[at + 7] = b'z';
    let msg = err_text(Cadrl::from_bytes(&meta, "meta"));
    assert!(msg.contains("meta") && msg.contains("mlp_dimz"), "{msg}");
    // Not a file; garbage never panics.
    let msg = err_text(Cadrl::load_safetensors("/nonexistent/nope.safetensors"));
    assert!(msg.contains("nope.safetensors"), "{msg}");
    for len in [0, 7, 8, 9, 100] {
        let junk: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
        assert!(Cadrl::from_bytes(&junk, "junk").is_err());
    }
}

#[test]
fn value_net_seam() {
    let a: Box<dyn ValueNet> = Box::new(Cadrl::new(&CadrlConfig::default(), 61));
    let mut b: Box<dyn ValueNet> = Box::new(Cadrl::new(&CadrlConfig::default(), 62));
    b.copy_from(a.as_ref());
    assert_eq!(a.to_bytes(), b.to_bytes());
    let c = a.clone();
    assert_eq!(c.to_bytes(), a.to_bytes());
    let x = batch(3, 2, 13, 63);
    let (mut oa, mut ob, mut att) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 6]);
    assert!(!a.forward_with_attention(&x, 3, 2, &mut Workspace::new(), &mut oa, &mut att));
    b.forward(&x, 3, 2, &mut Workspace::new(), &mut ob);
    assert_eq!(oa, ob);
}

#[test]
#[should_panic(expected = "a cadrl network cannot copy a sarl network")]
fn copy_from_another_kind_panics() {
    let mut a = Cadrl::new(&CadrlConfig::default(), 1);
    ValueNet::copy_from(&mut a, &Sarl::new(&SarlConfig::default(), 1));
}

#[test]
fn config_serde_round_trip_and_validation() {
    let c = CadrlConfig::default();
    let s = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<CadrlConfig>(&s).unwrap(), c);
    assert_eq!(serde_json::from_str::<CadrlConfig>("{}").unwrap(), c);
    assert!(serde_json::from_str::<CadrlConfig>(r#"{"hidden": 3}"#).is_err());
    assert!(
        CadrlConfig {
            mlp_dims: [150, 0, 100],
            ..c
        }
        .validate()
        .is_err()
    );
}
