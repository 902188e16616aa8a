//! LSTM-RL: against an independent f64 reference (PyTorch `nn.LSTM` formulas), a
//! hand-computed tiny case, finite-difference gradients through time, checkpoints.

mod common;

use common::*;
use herd_nn::{
    Cadrl, CadrlConfig, LstmRl, LstmRlConfig, LstmRlGrads, NnError, Sgd, ValueNet, Workspace,
};

fn sig(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Values straight from the formulas of `lstm_rl.py` (`h_0 = c_0 = 0`, gates i, f, g, o).
fn reference(p: &Params, cfg: &LstmRlConfig, input: &[f32], b: usize, n: usize) -> Vec<f64> {
    let (din, sd, h) = (cfg.input_dim, cfg.self_state_dim, cfg.lstm_hidden_dim);
    let (wih, whh) = (&p["lstm.weight_ih_l0"], &p["lstm.weight_hh_l0"]);
    let (bih, bhh) = (&p["lstm.bias_ih_l0"], &p["lstm.bias_hh_l0"]);
    (0..b)
        .map(|s| {
            let row = |t: usize| -> Vec<f64> {
                input[(s * n + t) * din..(s * n + t + 1) * din]
                    .iter()
                    .map(|&v| v as f64)
                    .collect()
            };
            let (mut hv, mut c) = (vec![0.0; h], vec![0.0; h]);
            for t in 0..n {
                let x = row(t);
                let z: Vec<f64> = (0..4 * h)
                    .map(|j| {
                        bih[j]
                            + bhh[j]
                            + (0..din).map(|k| wih[j * din + k] * x[k]).sum::<f64>()
                            + (0..h).map(|k| whh[j * h + k] * hv[k]).sum::<f64>()
                    })
                    .collect();
                for k in 0..h {
                    let (i, f) = (sig(z[k]), sig(z[h + k]));
                    let (g, o) = (z[2 * h + k].tanh(), sig(z[3 * h + k]));
                    c[k] = f * c[k] + i * g;
                    hv[k] = o * c[k].tanh();
                }
            }
            let mut joint = row(0)[..sd].to_vec();
            joint.extend_from_slice(&hv);
            mlp4(p, "mlp", &joint)
        })
        .collect()
}

fn cfg() -> LstmRlConfig {
    LstmRlConfig::default()
}

#[test]
fn parameter_count_and_names() {
    let m = LstmRl::new(&cfg(), 0);
    assert_eq!(m.num_params(), 46_851);
    let t = tensors(&m);
    let total: usize = t.iter().map(|(_, _, v)| v.len()).sum();
    assert_eq!(total, 46_851);
    let lstm: usize = t
        .iter()
        .filter(|(n, _, _)| n.starts_with("lstm."))
        .map(|(_, _, v)| v.len())
        .sum();
    assert_eq!(lstm, 13_000);
    let names: Vec<&str> = t.iter().map(|(n, _, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "mlp.0.weight",
            "mlp.0.bias",
            "mlp.2.weight",
            "mlp.2.bias",
            "mlp.4.weight",
            "mlp.4.bias",
            "mlp.6.weight",
            "mlp.6.bias",
            "lstm.weight_ih_l0",
            "lstm.weight_hh_l0",
            "lstm.bias_ih_l0",
            "lstm.bias_hh_l0",
        ]
    );
    for (n, s) in [
        ("lstm.weight_ih_l0", vec![200, 13]),
        ("lstm.weight_hh_l0", vec![200, 50]),
        ("lstm.bias_ih_l0", vec![200]),
        ("lstm.bias_hh_l0", vec![200]),
        ("mlp.0.weight", vec![150, 56]),
        ("mlp.6.bias", vec![1]),
    ] {
        assert_eq!(m.tensor_shape(n), Some(s), "{n}");
    }
    assert_eq!((m.kind(), m.row_dim()), ("lstm_rl", 13));
}

/// The documented draw order: the mlp's layers (weight, bias; `1/√fan_in`), then
/// `weight_ih`, `weight_hh`, `bias_ih`, `bias_hh` (`1/√H`), one ChaCha8 stream.
#[test]
fn init_is_pytorch_like_seeded_and_in_the_documented_order() {
    use rand::{RngExt, SeedableRng};
    let a = LstmRl::new(&cfg(), 42);
    assert_eq!(a.to_bytes(), LstmRl::new(&cfg(), 42).to_bytes());
    assert_ne!(a.to_bytes(), LstmRl::new(&cfg(), 43).to_bytes());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    for name in LstmRl::tensor_names() {
        let fan_in = if name.starts_with("lstm.") {
            50
        } else {
            let layer = name.rsplit_once('.').unwrap().0;
            a.tensor_shape(&format!("{layer}.weight")).unwrap()[1]
        };
        let bound = 1.0f32 / (fan_in as f32).sqrt();
        let t = a.tensor(&name).unwrap();
        let want: Vec<f32> = (0..t.len())
            .map(|_| rng.random_range(-bound..bound))
            .collect();
        assert_eq!(t, want, "{name}");
    }
}

#[test]
fn forward_matches_f64_reference() {
    let m = LstmRl::new(&cfg(), 7);
    let p = params_of(&m);
    let mut ws = Workspace::new();
    for &(b, n) in &[(1, 1), (1, 5), (3, 7), (81, 5), (100, 5), (4, 1), (2, 13)] {
        let x = batch(b, n, 13, 100 + b as u64 * 31 + n as u64);
        let mut out = vec![0.0; b];
        m.forward(&x, b, n, &mut ws, &mut out);
        for (o, r) in out.iter().zip(reference(&p, &cfg(), &x, b, n)) {
            assert!(
                (*o as f64 - r).abs() <= 1e-5 * (1.0 + r.abs()),
                "b={b} n={n}: {o} vs {r}"
            );
        }
    }
}

/// Input 2, self state 1, hidden 1, mlp widths 1: two steps worked by hand.
///
/// ```text
/// x_1 = [0.5, −1], x_2 = [0.25, 2]; W_ih rows (i, f, g, o) = [0.1, 0.2], [0.3, −0.1],
/// [0.5, 0.4], [−0.2, 0.3]; W_hh = [0.6, −0.5, 0.7, 0.2]; b_ih = [0.1, 0, −0.1, 0.05];
/// b_hh = [0, 0.2, 0.1, −0.05].
/// t = 1: z = [−0.05, 0.45, −0.15, −0.4] → i = 0.4875026, f = 0.6106392, g = −0.1488850,
///        o = 0.4013123; c = i·g = −0.0725818; h = o·tanh(c) = −0.0290769
/// t = 2: z = [0.5075538, 0.0895385, 0.9046461, 0.5441846] → i = 0.6242329,
///        f = 0.5223697, g = 0.7185526, o = 0.6327853; c = f·c + i·g = 0.4106296;
///        h = 0.2461580
/// mlp: a = relu(1·S + 2·h + 0.5) = relu(0.5 + 0.4923160 + 0.5) = 1.4923160 (then ×1 twice)
///      V = −1.5·a + 0.25 = −1.9884740
/// ```
#[test]
fn tiny_case_by_hand() {
    let c = LstmRlConfig {
        input_dim: 2,
        self_state_dim: 1,
        lstm_hidden_dim: 1,
        mlp_dims: [1, 1, 1],
    };
    assert_eq!(c.num_params(), 4 * 3 + 8 + (2 + 1) + 2 + 2 + 2);
    let mut m = LstmRl::new(&c, 0);
    for (n, v) in [
        (
            "lstm.weight_ih_l0",
            &[0.1f32, 0.2, 0.3, -0.1, 0.5, 0.4, -0.2, 0.3][..],
        ),
        ("lstm.weight_hh_l0", &[0.6, -0.5, 0.7, 0.2]),
        ("lstm.bias_ih_l0", &[0.1, 0.0, -0.1, 0.05]),
        ("lstm.bias_hh_l0", &[0.0, 0.2, 0.1, -0.05]),
        ("mlp.0.weight", &[1.0, 2.0]),
        ("mlp.0.bias", &[0.5]),
        ("mlp.2.weight", &[1.0]),
        ("mlp.2.bias", &[0.0]),
        ("mlp.4.weight", &[1.0]),
        ("mlp.4.bias", &[0.0]),
        ("mlp.6.weight", &[-1.5]),
        ("mlp.6.bias", &[0.25]),
    ] {
        assert!(m.set_tensor(n, v), "{n}");
    }
    assert!(!m.set_tensor("lstm.bias_hh_l0", &[0.0; 3]));
    let x = [0.5f32, -1.0, 0.25, 2.0];
    let mut out = [0.0f32];
    m.forward(&x, 1, 2, &mut Workspace::new(), &mut out);
    assert!(
        (out[0] as f64 - -1.988_474_045_449_131_6).abs() < 1e-6,
        "{}",
        out[0]
    );
    // Read the other way round (same steps by hand): S = 0.25, h_2 = 0.1152346,
    // a = 0.25 + 0.2304692 + 0.5 = 0.9804692, V = −1.2207037.
    let xr = [0.25f32, 2.0, 0.5, -1.0];
    m.forward(&xr, 1, 2, &mut Workspace::new(), &mut out);
    assert!(
        (out[0] as f64 - -1.220_703_741_438_034_8).abs() < 1e-6,
        "{}",
        out[0]
    );
}

#[test]
fn row_order_matters() {
    let m = LstmRl::new(&cfg(), 3);
    let (b, n) = (4, 5);
    let x = batch(b, n, 13, 4);
    let mut ws = Workspace::new();
    let mut v = vec![0.0; b];
    m.forward(&x, b, n, &mut ws, &mut v);
    // Reverse the humans of each sample, keeping the self state (shared by all rows).
    let mut xr = x.clone();
    for s in 0..b {
        for t in 0..n {
            let src = (s * n + (n - 1 - t)) * 13;
            xr[(s * n + t) * 13..(s * n + t + 1) * 13].copy_from_slice(&x[src..src + 13]);
        }
    }
    let mut vr = vec![0.0; b];
    m.forward(&xr, b, n, &mut ws, &mut vr);
    let p = params_of(&m);
    for s in 0..b {
        assert!(
            (v[s] - vr[s]).abs() > 1e-6,
            "sample {s}: {} vs {}",
            v[s],
            vr[s]
        );
    }
    for (o, r) in vr.iter().zip(reference(&p, &cfg(), &xr, b, n)) {
        assert!((*o as f64 - r).abs() <= 1e-5 * (1.0 + r.abs()));
    }
}

#[test]
fn gradient_check_all_tensors() {
    let m = LstmRl::new(&cfg(), 11);
    let (b, n) = (3, 4);
    let x = batch(b, n, 13, 5);
    let y = targets(b, 6);
    let mut ws = Workspace::new();
    let mut g = LstmRlGrads::zeros(&m);
    let loss = m.gradients(&x, b, n, &y, &mut ws, &mut g);
    let p0 = params_of(&m);
    let ref_loss = |p: &Params| mse(&reference(p, &cfg(), &x, b, n), &y);
    let rl = ref_loss(&p0);
    assert!(
        (loss as f64 - rl).abs() <= 1e-5 * (1.0 + rl),
        "loss {loss} vs {rl}"
    );
    let worst = check_gradients(
        &p0,
        &LstmRl::tensor_names(),
        |n| g.tensor(n).unwrap(),
        ref_loss,
    );
    eprintln!("worst relative gradient error {worst:e}");
    // One human: h_0 = 0, so W_hh gets no gradient; the biases get the same one.
    let mut g1 = LstmRlGrads::zeros(&m);
    m.gradients(&x[..13], 1, 1, &y[..1], &mut ws, &mut g1);
    assert!(
        g1.tensor("lstm.weight_hh_l0")
            .unwrap()
            .iter()
            .all(|&v| v == 0.0)
    );
    assert_eq!(g1.tensor("lstm.bias_ih_l0"), g1.tensor("lstm.bias_hh_l0"));
}

#[test]
fn sgd_two_steps_match_formula() {
    let mut m = LstmRl::new(&cfg(), 13);
    let (b, n) = (4, 3);
    let x = batch(b, n, 13, 14);
    let y = targets(b, 15);
    let (lr, mom) = (0.01f32, 0.9f32);
    let mut opt = Sgd::new(lr, mom);
    let mut ws = Workspace::new();
    let p0 = m.clone();
    let mut g1 = LstmRlGrads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g1);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    let p1 = m.clone();
    let mut g2 = LstmRlGrads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g2);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    for name in LstmRl::tensor_names() {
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
}

#[test]
fn training_reduces_loss() {
    let mut m = LstmRl::new(&cfg(), 21);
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
    let m = LstmRl::new(&cfg(), 81);
    let x = batch(100, 5, 13, 82);
    assert_batch_independent(&m, &x, 100, 5);
}

#[test]
fn all_kernel_paths_bit_identical_end_to_end() {
    assert_same_bits_on_every_path(|| Box::new(LstmRl::new(&cfg(), 71)));
}

#[test]
fn safetensors_round_trip_bit_exact() {
    let d = tmpdir("lstm-rt");
    assert_checkpoint_round_trip(
        LstmRl::new(&cfg(), 41),
        |p| LstmRl::load_safetensors(p).unwrap(),
        &d,
    );
    let small_cfg = LstmRlConfig {
        input_dim: 9,
        self_state_dim: 4,
        lstm_hidden_dim: 7,
        mlp_dims: [20, 10, 5],
    };
    let small = LstmRl::new(&small_cfg, 3);
    assert_eq!(LstmRl::from_bytes(&small.to_bytes(), "mem").unwrap(), small);
    // Without metadata, every size (self_state_dim included) is inferred from the shapes.
    assert_eq!(
        LstmRl::from_bytes(&plain_file(&tensors(&small)), "plain").unwrap(),
        small
    );
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn corrupt_and_other_kind_files_give_clear_errors() {
    let m = LstmRl::new(&cfg(), 51);
    let t = tensors(&m);
    let bytes = m.to_bytes();
    assert_eq!(LstmRl::from_bytes(&plain_file(&t), "plain").unwrap(), m);

    let cadrl = Cadrl::new(&CadrlConfig::default(), 1);
    let msg = err_text(LstmRl::from_bytes(&cadrl.to_bytes(), "cadrl.safetensors"));
    assert!(
        msg.contains("cadrl.safetensors")
            && msg.contains("holds a `cadrl` network, not a `lstm_rl` network"),
        "{msg}"
    );
    assert!(matches!(
        Cadrl::from_bytes(&plain_file(&t), "x"),
        Err(NnError::WrongKind {
            expected: "cadrl",
            found: "lstm_rl",
            ..
        })
    ));
    let mut opt = Sgd::new(0.01, 0.9);
    let mut lstm = m.clone();
    lstm.train_step(
        &batch(2, 2, 13, 1),
        2,
        2,
        &[0.0, 1.0],
        &mut opt,
        &mut Workspace::new(),
    );
    let msg = err_text(cadrl.optimizer_from_bytes(&lstm.optimizer_to_bytes(&opt), "o.st"));
    assert!(msg.contains("o.st") && msg.contains("`lstm_rl`"), "{msg}");

    let msg = err_text(LstmRl::from_bytes(&bytes[..bytes.len() - 10], "trunc"));
    assert!(msg.contains("trunc") && msg.contains("truncated"), "{msg}");
    let mut bad = t.clone();
    bad[9] = (
        "lstm.weight_hh_l0".into(),
        vec![200, 49],
        bad[9].2[..9800].to_vec(),
    );
    let msg = err_text(LstmRl::from_bytes(&plain_file(&bad), "shape"));
    assert!(
        msg.contains("`lstm.weight_hh_l0`") || msg.contains("`lstm.weight_ih_l0`"),
        "{msg}"
    );
    let mut bad = t.clone();
    bad[11].2[3] = f32::INFINITY;
    let msg = err_text(LstmRl::from_bytes(&plain_file(&bad), "inf"));
    assert!(
        msg.contains("`lstm.bias_hh_l0`") && msg.contains("non-finite"),
        "{msg}"
    );
    let bad: Vec<_> = t
        .iter()
        .filter(|(n, _, _)| n != "lstm.bias_ih_l0")
        .cloned()
        .collect();
    let msg = err_text(LstmRl::from_bytes(&plain_file(&bad), "missing"));
    assert!(
        msg.contains("missing") && msg.contains("`lstm.bias_ih_l0`"),
        "{msg}"
    );
    for len in [0, 7, 8, 9, 100] {
        let junk: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
        assert!(LstmRl::from_bytes(&junk, "junk").is_err());
    }
}

#[test]
fn value_net_seam_and_config() {
    let a: Box<dyn ValueNet> = Box::new(LstmRl::new(&cfg(), 61));
    let mut b: Box<dyn ValueNet> = Box::new(LstmRl::new(&cfg(), 62));
    b.copy_from(a.as_ref());
    assert_eq!(a.to_bytes(), b.to_bytes());
    assert_eq!(a.clone().to_bytes(), a.to_bytes());
    let x = batch(3, 2, 13, 63);
    let (mut oa, mut ob) = (vec![0.0; 3], vec![0.0; 3]);
    a.forward(&x, 3, 2, &mut Workspace::new(), &mut oa);
    b.forward(&x, 3, 2, &mut Workspace::new(), &mut ob);
    assert_eq!(oa, ob);
    let c = cfg();
    let s = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<LstmRlConfig>(&s).unwrap(), c);
    assert_eq!(serde_json::from_str::<LstmRlConfig>("{}").unwrap(), c);
    assert!(serde_json::from_str::<LstmRlConfig>(r#"{"with_om": true}"#).is_err());
    assert!(
        LstmRlConfig {
            self_state_dim: 14,
            ..cfg()
        }
        .validate()
        .is_err()
    );
    assert!(
        LstmRlConfig {
            lstm_hidden_dim: 0,
            ..cfg()
        }
        .validate()
        .is_err()
    );
}
