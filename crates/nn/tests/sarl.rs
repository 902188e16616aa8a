//! Correctness tests against an independent, unfused f64 reference implementation.

use herd_nn::{Grads, NnError, Sarl, SarlConfig, Sgd, Workspace};

mod common;
use common::{
    Params, assert_batch_independent, assert_same_bits_on_every_path, check_gradients, targets,
};

// ---------------------------------------------------------------- reference (f64)

fn params_of(m: &Sarl) -> Params {
    Sarl::tensor_names()
        .into_iter()
        .map(|n| {
            let v = m.tensor(&n).unwrap().iter().map(|&x| x as f64).collect();
            (n, v)
        })
        .collect()
}

/// y = W x + b with W `[out, in]` row-major.
fn linear(p: &Params, layer: &str, x: &[f64]) -> Vec<f64> {
    let w = &p[&format!("{layer}.weight")];
    let b = &p[&format!("{layer}.bias")];
    let out = b.len();
    let inp = x.len();
    assert_eq!(w.len(), out * inp);
    (0..out)
        .map(|o| b[o] + (0..inp).map(|i| w[o * inp + i] * x[i]).sum::<f64>())
        .collect()
}

fn relu(v: Vec<f64>) -> Vec<f64> {
    v.into_iter().map(|x| x.max(0.0)).collect()
}

/// Values and attention weights of each sample, straight from the formulas.
fn reference(p: &Params, input: &[f32], b: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut values = Vec::new();
    let mut attn = Vec::new();
    for s in 0..b {
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                input[(s * n + i) * 13..(s * n + i + 1) * 13]
                    .iter()
                    .map(|&x| x as f64)
                    .collect()
            })
            .collect();
        let e: Vec<Vec<f64>> = rows
            .iter()
            .map(|x| relu(linear(p, "mlp1.2", &relu(linear(p, "mlp1.0", x)))))
            .collect();
        let h: Vec<Vec<f64>> = e
            .iter()
            .map(|e| linear(p, "mlp2.2", &relu(linear(p, "mlp2.0", e))))
            .collect();
        let mut em = vec![0.0; e[0].len()];
        for ei in &e {
            for (m, x) in em.iter_mut().zip(ei) {
                *m += x / n as f64;
            }
        }
        let scores: Vec<f64> = e
            .iter()
            .map(|ei| {
                let mut cat = ei.clone();
                cat.extend_from_slice(&em);
                let a = relu(linear(p, "attention.0", &cat));
                let a = relu(linear(p, "attention.2", &a));
                linear(p, "attention.4", &a)[0]
            })
            .collect();
        // CrowdNav: exp(scores) / sum(exp(scores)).
        let ex: Vec<f64> = scores.iter().map(|s| s.exp()).collect();
        let sum: f64 = ex.iter().sum();
        let w: Vec<f64> = ex.iter().map(|x| x / sum).collect();
        let mut joint: Vec<f64> = rows[0][..6].to_vec();
        let hdim = h[0].len();
        joint.extend((0..hdim).map(|k| (0..n).map(|i| w[i] * h[i][k]).sum::<f64>()));
        let a = relu(linear(p, "mlp3.0", &joint));
        let a = relu(linear(p, "mlp3.2", &a));
        let a = relu(linear(p, "mlp3.4", &a));
        values.push(linear(p, "mlp3.6", &a)[0]);
        attn.extend(w);
    }
    (values, attn)
}

fn ref_loss(p: &Params, input: &[f32], b: usize, n: usize, y: &[f32]) -> f64 {
    let (v, _) = reference(p, input, b, n);
    v.iter()
        .zip(y)
        .map(|(v, &y)| (v - y as f64).powi(2))
        .sum::<f64>()
        / b as f64
}

// ---------------------------------------------------------------- data

/// A plausible batch of SARL's 13-value rows ([`common::batch`]).
fn batch(b: usize, n: usize, seed: u64) -> Vec<f32> {
    common::batch(b, n, 13, seed)
}

// ---------------------------------------------------------------- tests

#[test]
fn parameter_count() {
    let m = Sarl::new(&SarlConfig::default(), 0);
    assert_eq!(m.num_params(), 96_502);
    let total: usize = Sarl::tensor_names()
        .iter()
        .map(|n| m.tensor(n).unwrap().len())
        .sum();
    assert_eq!(total, 96_502);
    assert_eq!(m.tensor_shape("attention.0.weight"), Some(vec![100, 200]));
    assert_eq!(m.tensor_shape("mlp3.0.weight"), Some(vec![150, 56]));
    assert_eq!(m.tensor_shape("mlp3.6.bias"), Some(vec![1]));
}

#[test]
fn init_is_pytorch_like_and_seeded() {
    let a = Sarl::new(&SarlConfig::default(), 42);
    let b = Sarl::new(&SarlConfig::default(), 42);
    let c = Sarl::new(&SarlConfig::default(), 43);
    assert_eq!(a, b);
    assert_ne!(a, c);
    for n in Sarl::tensor_names() {
        let fan_in = a
            .tensor_shape(&format!("{}.weight", n.rsplit_once('.').unwrap().0))
            .unwrap()[1];
        let bound = 1.0 / (fan_in as f32).sqrt();
        let t = a.tensor(&n).unwrap();
        assert!(t.iter().all(|x| x.abs() <= bound), "{n}");
        let max = t.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        if t.len() > 50 {
            assert!(max > 0.8 * bound, "{n} spans the range");
        }
    }
}

#[test]
fn forward_matches_f64_reference_various_shapes() {
    let m = Sarl::new(&SarlConfig::default(), 7);
    let p = params_of(&m);
    let mut ws = Workspace::new();
    for &(b, n) in &[(1, 1), (1, 5), (3, 7), (9, 5), (100, 5), (4, 1), (2, 13)] {
        let x = batch(b, n, 100 + b as u64 * 31 + n as u64);
        let mut out = vec![0.0; b];
        let mut att = vec![0.0; b * n];
        m.forward_with_attention(&x, b, n, &mut ws, &mut out, &mut att);
        let (rv, ra) = reference(&p, &x, b, n);
        for (o, r) in out.iter().zip(&rv) {
            let err = (*o as f64 - r).abs();
            assert!(err <= 1e-5 * (1.0 + r.abs()), "b={b} n={n}: {o} vs {r}");
        }
        for (o, r) in att.iter().zip(&ra) {
            assert!(
                (*o as f64 - r).abs() <= 1e-5,
                "attention b={b} n={n}: {o} vs {r}"
            );
        }
        for s in 0..b {
            let sum: f32 = att[s * n..(s + 1) * n].iter().sum();
            assert!((sum - 1.0).abs() < 1e-5);
        }
        // forward() agrees with forward_with_attention().
        let mut out2 = vec![0.0; b];
        m.forward(&x, b, n, &mut ws, &mut out2);
        assert_eq!(out, out2);
    }
}

#[test]
fn workspace_reuse_across_shapes_is_clean() {
    let m = Sarl::new(&SarlConfig::default(), 9);
    let x_small = batch(2, 3, 1);
    let x_big = batch(50, 9, 2);
    let mut fresh = vec![0.0; 2];
    m.forward(&x_small, 2, 3, &mut Workspace::new(), &mut fresh);
    let mut ws = Workspace::new();
    let mut big = vec![0.0; 50];
    m.forward(&x_big, 50, 9, &mut ws, &mut big);
    let mut reused = vec![0.0; 2];
    m.forward(&x_small, 2, 3, &mut ws, &mut reused);
    assert_eq!(fresh, reused);
}

/// Analytic f32 gradients of the optimised code vs central differences of the f64
/// reference, for every parameter tensor (a sample of entries per weight matrix, all
/// entries of small tensors).
#[test]
fn gradient_check_all_tensors() {
    let m = Sarl::new(&SarlConfig::default(), 11);
    let (b, n) = (3, 4);
    let x = batch(b, n, 5);
    let y = targets(b, 6);
    let mut ws = Workspace::new();
    let mut g = Grads::zeros(&m);
    let loss = m.gradients(&x, b, n, &y, &mut ws, &mut g);
    let p0 = params_of(&m);
    let rl = ref_loss(&p0, &x, b, n, &y);
    assert!(
        (loss as f64 - rl).abs() <= 1e-5 * (1.0 + rl),
        "loss {loss} vs {rl}"
    );

    let worst = check_gradients(
        &p0,
        &Sarl::tensor_names(),
        |name| g.tensor(name).unwrap(),
        |p| ref_loss(p, &x, b, n, &y),
    );
    eprintln!("worst relative gradient error {worst:e}");
}

#[test]
fn gradients_do_not_depend_on_batch_neighbours_layout() {
    // N = 1 and N = 7 gradients are finite and the loss matches the reference.
    let m = Sarl::new(&SarlConfig::default(), 12);
    let mut ws = Workspace::new();
    for &(b, n) in &[(1, 1), (2, 7), (1, 7)] {
        let x = batch(b, n, 40 + n as u64);
        let y = targets(b, 41);
        let mut g = Grads::zeros(&m);
        let loss = m.gradients(&x, b, n, &y, &mut ws, &mut g);
        let rl = ref_loss(&params_of(&m), &x, b, n, &y);
        assert!((loss as f64 - rl).abs() <= 1e-5 * (1.0 + rl));
        for name in Sarl::tensor_names() {
            assert!(g.tensor(&name).unwrap().iter().all(|v| v.is_finite()));
        }
    }
}

/// Two steps of momentum SGD through the public API equal the torch.optim.SGD formulas
/// applied by hand (bit-exact, same f32 operations).
#[test]
fn sgd_two_steps_match_formula() {
    let mut m = Sarl::new(&SarlConfig::default(), 13);
    let (b, n) = (4, 3);
    let x = batch(b, n, 14);
    let y = targets(b, 15);
    let (lr, mom) = (0.01f32, 0.9f32);
    let mut opt = Sgd::new(lr, mom);
    let mut ws = Workspace::new();

    let p0 = m.clone();
    let mut g1 = Grads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g1);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    let p1 = m.clone();
    let mut g2 = Grads::zeros(&m);
    m.gradients(&x, b, n, &y, &mut ws, &mut g2);
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);

    for name in Sarl::tensor_names() {
        let (w0, w1, w2) = (
            p0.tensor(&name).unwrap(),
            p1.tensor(&name).unwrap(),
            m.tensor(&name).unwrap(),
        );
        let (a, b2) = (g1.tensor(&name).unwrap(), g2.tensor(&name).unwrap());
        for i in 0..w0.len() {
            let buf1 = a[i];
            assert_eq!(w1[i], w0[i] - lr * buf1, "{name}[{i}] step 1");
            let buf2 = mom * buf1 + b2[i];
            assert_eq!(w2[i], w1[i] - lr * buf2, "{name}[{i}] step 2");
        }
        assert_eq!(
            opt.momentum_buffer(&m, &name).unwrap()[0],
            mom * a[0] + b2[0]
        );
    }
}

#[test]
fn training_reduces_loss() {
    let mut m = Sarl::new(&SarlConfig::default(), 21);
    let (b, n) = (16, 5);
    let x = batch(b, n, 22);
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
fn determinism_bit_identical() {
    let run = || {
        let mut m = Sarl::new(&SarlConfig::default(), 31);
        let mut opt = Sgd::new(0.001, 0.9);
        let mut ws = Workspace::new();
        let x = batch(100, 5, 32);
        let y = targets(100, 33);
        let mut losses = Vec::new();
        for _ in 0..2 {
            losses.push(m.train_step(&x, 100, 5, &y, &mut opt, &mut ws).to_bits());
        }
        (m.to_bytes(), losses)
    };
    assert_eq!(run(), run());
}

fn tmpdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("herd-nn-test-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn safetensors_round_trip_bit_exact() {
    let d = tmpdir("rt");
    let path = d.join("model.safetensors");
    let mut m = Sarl::new(&SarlConfig::default(), 41);
    let mut opt = Sgd::new(0.001, 0.9);
    let mut ws = Workspace::new();
    let x = batch(8, 5, 42);
    let y = targets(8, 43);
    m.train_step(&x, 8, 5, &y, &mut opt, &mut ws);
    m.save_safetensors(&path).unwrap();
    opt.save_safetensors(&m, d.join("opt.safetensors")).unwrap();
    let m2 = Sarl::load_safetensors(&path).unwrap();
    assert_eq!(m, m2);
    let mut opt2 = Sgd::load_safetensors(d.join("opt.safetensors"), &m2).unwrap();
    assert_eq!(opt, opt2);
    // Resuming is bit-exact.
    let mut m2 = m2;
    m.train_step(&x, 8, 5, &y, &mut opt, &mut ws);
    m2.train_step(&x, 8, 5, &y, &mut opt2, &mut Workspace::new());
    assert_eq!(m.to_bytes(), m2.to_bytes());
    assert_eq!(opt, opt2);
    // Optimiser before the first step round-trips too.
    let fresh = Sgd::new(0.1, 0.5);
    assert_eq!(
        Sgd::from_bytes(&fresh.to_bytes(&m), "mem", &m).unwrap(),
        fresh
    );
    // No temp files left behind.
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Rewrites the file with one tensor replaced (shape/data) using the safetensors crate.
fn write_modified(
    src: &Sarl,
    path: &std::path::Path,
    edit: impl Fn(&str, Vec<usize>, Vec<f32>) -> Option<(Vec<usize>, Vec<f32>)>,
) {
    let mut owned = Vec::new();
    for n in Sarl::tensor_names() {
        if let Some((s, v)) = edit(&n, src.tensor_shape(&n).unwrap(), src.tensor(&n).unwrap()) {
            let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            owned.push((n, s, bytes));
        }
    }
    let views: Vec<_> = owned
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b)
                    .unwrap(),
            )
        })
        .collect();
    let bytes = safetensors::tensor::serialize(views, None).unwrap();
    std::fs::write(path, bytes).unwrap();
}

fn err_text(r: Result<Sarl, NnError>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn corrupt_files_give_clear_errors() {
    let d = tmpdir("bad");
    let m = Sarl::new(&SarlConfig::default(), 51);
    let good = d.join("good.safetensors");
    m.save_safetensors(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    // Files without our metadata (PyTorch-style) load, with inferred sizes.
    let plain = d.join("plain.safetensors");
    write_modified(&m, &plain, |_, s, v| Some((s, v)));
    assert_eq!(Sarl::load_safetensors(&plain).unwrap(), m);

    // Truncated: the last tensor's data is cut.
    let trunc = d.join("trunc.safetensors");
    std::fs::write(&trunc, &bytes[..bytes.len() - 10]).unwrap();
    let msg = err_text(Sarl::load_safetensors(&trunc));
    assert!(msg.contains("trunc.safetensors"), "{msg}");
    assert!(msg.contains("truncated"), "{msg}");
    assert!(
        msg.contains('`') && msg.contains(".weight") || msg.contains(".bias"),
        "{msg}"
    );

    // Truncated inside the header.
    std::fs::write(&trunc, &bytes[..20]).unwrap();
    let msg = err_text(Sarl::load_safetensors(&trunc));
    assert!(
        msg.contains("trunc.safetensors") && msg.contains("header"),
        "{msg}"
    );

    // Wrong shape.
    let shape = d.join("shape.safetensors");
    write_modified(&m, &shape, |n, s, v| {
        if n == "mlp2.0.weight" {
            Some((vec![100, 99], v[..9900].to_vec()))
        } else {
            Some((s, v))
        }
    });
    let msg = err_text(Sarl::load_safetensors(&shape));
    assert!(
        msg.contains("shape.safetensors") && msg.contains("`mlp2.0.weight`"),
        "{msg}"
    );
    assert!(
        msg.contains("[100, 99]") && msg.contains("[100, 100]"),
        "{msg}"
    );

    // NaN value.
    let nan = d.join("nan.safetensors");
    write_modified(&m, &nan, |n, s, mut v| {
        if n == "attention.2.bias" {
            v[3] = f32::NAN;
        }
        Some((s, v))
    });
    let msg = err_text(Sarl::load_safetensors(&nan));
    assert!(
        msg.contains("nan.safetensors") && msg.contains("`attention.2.bias`"),
        "{msg}"
    );
    assert!(msg.contains("non-finite"), "{msg}");

    // Missing tensor.
    let missing = d.join("missing.safetensors");
    write_modified(&m, &missing, |n, s, v| {
        (n != "mlp3.4.bias").then_some((s, v))
    });
    let msg = err_text(Sarl::load_safetensors(&missing));
    assert!(
        msg.contains("missing.safetensors") && msg.contains("`mlp3.4.bias`"),
        "{msg}"
    );
    assert!(msg.contains("missing"), "{msg}");

    // Not a file at all.
    let msg = err_text(Sarl::load_safetensors(d.join("nope.safetensors")));
    assert!(msg.contains("nope.safetensors"), "{msg}");

    // Garbage bytes never panic.
    for len in [0, 7, 8, 9, 100] {
        let junk: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
        assert!(Sarl::from_bytes(&junk, "junk").is_err());
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn copy_from_makes_equal() {
    let a = Sarl::new(&SarlConfig::default(), 61);
    let mut b = Sarl::new(&SarlConfig::default(), 62);
    b.copy_from(&a);
    assert_eq!(a, b);
    let x = batch(3, 2, 63);
    let (mut oa, mut ob) = (vec![0.0; 3], vec![0.0; 3]);
    a.forward(&x, 3, 2, &mut Workspace::new(), &mut oa);
    b.forward(&x, 3, 2, &mut Workspace::new(), &mut ob);
    assert_eq!(oa, ob);
}

#[test]
fn config_serde_round_trip() {
    let c = SarlConfig::default();
    let s = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<SarlConfig>(&s).unwrap(), c);
}

/// Forward, backward and update give the same bits on every GEMM path (AVX-512,
/// AVX2+FMA, scalar), i.e. on machines with and without AVX-512.
#[test]
fn all_kernel_paths_bit_identical_end_to_end() {
    assert_same_bits_on_every_path(|| Box::new(Sarl::new(&SarlConfig::default(), 71)));
}

/// A sample's value is the same bits whatever else is in its batch and however large the
/// batch is: the trainer relies on it to evaluate each replay slot's target once and reuse it.
#[test]
fn forward_of_a_sample_does_not_depend_on_its_batch() {
    let m = Sarl::new(&SarlConfig::default(), 81);
    assert_batch_independent(&m, &batch(100, 5, 82), 100, 5);
}
