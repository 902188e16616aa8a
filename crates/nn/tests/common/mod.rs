//! Helpers shared by the SARL, CADRL, LSTM-RL, family and layers tests: deterministic
//! data, f64 layers, finite-difference gradient checks, metadata-free safetensors files.
#![allow(dead_code)]

use std::collections::HashMap;

/// Named f64 copies of a network's tensors (PyTorch layout).
pub type Params = HashMap<String, Vec<f64>>;

/// `(name, PyTorch shape, data)` of every tensor of a network, through the `ValueNet` seam.
pub fn tensors(net: &dyn herd_nn::ValueNet) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    net.tensor_names()
        .into_iter()
        .map(|n| {
            let (s, v) = net.tensor(&n).unwrap();
            (n, s, v)
        })
        .collect()
}

pub fn params_of(net: &dyn herd_nn::ValueNet) -> Params {
    tensors(net)
        .into_iter()
        .map(|(n, _, v)| (n, v.iter().map(|&x| x as f64).collect()))
        .collect()
}

/// y = W x + b with W `[out, in]` row-major.
pub fn linear(p: &Params, layer: &str, x: &[f64]) -> Vec<f64> {
    let w = &p[&format!("{layer}.weight")];
    let b = &p[&format!("{layer}.bias")];
    let out = b.len();
    let inp = x.len();
    assert_eq!(w.len(), out * inp);
    (0..out)
        .map(|o| b[o] + (0..inp).map(|i| w[o * inp + i] * x[i]).sum::<f64>())
        .collect()
}

pub fn relu(v: Vec<f64>) -> Vec<f64> {
    v.into_iter().map(|x| x.max(0.0)).collect()
}

/// CrowdNav's `mlp(·, [a, b, c, 1])` under module `prefix` (`prefix.0`, `.2`, `.4`, `.6`).
pub fn mlp4(p: &Params, prefix: &str, x: &[f64]) -> f64 {
    let a = relu(linear(p, &format!("{prefix}.0"), x));
    let a = relu(linear(p, &format!("{prefix}.2"), &a));
    let a = relu(linear(p, &format!("{prefix}.4"), &a));
    linear(p, &format!("{prefix}.6"), &a)[0]
}

pub fn mse(v: &[f64], y: &[f32]) -> f64 {
    v.iter()
        .zip(y)
        .map(|(v, &y)| (v - y as f64).powi(2))
        .sum::<f64>()
        / v.len() as f64
}

pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
}

/// A plausible batch of `dim`-feature rows: a 6-value self state shared by the rows of a
/// sample, the rest per human.
pub fn batch(b: usize, n: usize, dim: usize, seed: u64) -> Vec<f32> {
    let mut r = Lcg(seed);
    let mut v = Vec::with_capacity(b * n * dim);
    for _ in 0..b {
        let selfs: Vec<f32> = (0..6).map(|_| r.range(-1.5, 1.5)).collect();
        for _ in 0..n {
            v.extend_from_slice(&selfs);
            for _ in 6..dim {
                v.push(r.range(-2.0, 2.0));
            }
        }
    }
    v
}

pub fn targets(b: usize, seed: u64) -> Vec<f32> {
    let mut r = Lcg(seed);
    (0..b).map(|_| r.range(-0.5, 1.0)).collect()
}

/// Analytic f32 gradients (`analytic(name)`, PyTorch layout) against central differences
/// of the f64 reference loss, for every tensor: all entries of small tensors, random ones
/// plus the 16 largest of big ones. Returns the worst relative error.
pub fn check_gradients(
    p0: &Params,
    names: &[String],
    analytic: impl Fn(&str) -> Vec<f32>,
    loss: impl Fn(&Params) -> f64,
) -> f64 {
    let eps = 1e-5;
    let mut r = Lcg(99);
    let mut worst = 0.0f64;
    for name in names {
        let analytic = analytic(name);
        let len = analytic.len();
        assert_eq!(len, p0[name].len(), "{name}");
        let idx: Vec<usize> = if len <= 64 {
            (0..len).collect()
        } else {
            let mut v: Vec<usize> = (0..24)
                .map(|_| (r.next() * len as f32) as usize % len)
                .collect();
            let mut order: Vec<usize> = (0..len).collect();
            order.sort_by(|&a, &b| analytic[b].abs().total_cmp(&analytic[a].abs()));
            v.extend_from_slice(&order[..16]);
            v
        };
        let scale = analytic.iter().fold(0.0f32, |m, x| m.max(x.abs())) as f64;
        assert!(scale > 0.0, "{name}: gradient is identically zero");
        let mut p = p0.clone();
        for &i in &idx {
            let orig = p[name][i];
            p.get_mut(name).unwrap()[i] = orig + eps;
            let lp = loss(&p);
            p.get_mut(name).unwrap()[i] = orig - eps;
            let lm = loss(&p);
            p.get_mut(name).unwrap()[i] = orig;
            let fd = (lp - lm) / (2.0 * eps);
            let a = analytic[i] as f64;
            let err = (a - fd).abs() / (fd.abs() + 1e-3 * scale + 1e-7);
            worst = worst.max(err);
            assert!(
                err < 2e-3,
                "{name}[{i}]: analytic {a:e} vs finite difference {fd:e}"
            );
        }
    }
    worst
}

pub fn tmpdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("herd-nn-test-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// safetensors bytes of `tensors` without metadata (what PyTorch's `save_file` writes).
pub fn plain_file(tensors: &[(String, Vec<usize>, Vec<f32>)]) -> Vec<u8> {
    let owned: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, s, v)| {
            (
                n.clone(),
                s.clone(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect();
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
    safetensors::tensor::serialize(views, None).unwrap()
}

pub fn err_text<T: std::fmt::Debug>(r: Result<T, herd_nn::NnError>) -> String {
    match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e.to_string(),
    }
}

/// Checks that `forward` gives each sample the same bits whatever else is in its batch, on
/// every kernel path the CPU has.
pub fn assert_batch_independent(net: &dyn herd_nn::ValueNet, x: &[f32], b: usize, n: usize) {
    use herd_nn::Workspace;
    use herd_nn::kernel::{KernelPath, on_path, supported};
    let row = n * net.row_dim();
    let mut ws = Workspace::new();
    for path in [KernelPath::Scalar, KernelPath::Avx2Fma, KernelPath::Avx512] {
        if !supported(path) {
            continue;
        }
        let ((), calls) = on_path(path, || {
            let mut full = vec![0.0; b];
            net.forward(x, b, n, &mut ws, &mut full);
            for (size, stride) in [(1, 1), (2, 37), (3, 11), (7, 13), (16, 3), (33, 3), (99, 1)] {
                let size = size.min(b);
                let picks: Vec<usize> = (0..size).map(|k| (5 + k * stride) % b).collect();
                let sub: Vec<f32> = picks
                    .iter()
                    .flat_map(|&i| x[i * row..(i + 1) * row].iter().copied())
                    .collect();
                let mut out = vec![0.0; size];
                net.forward(&sub, size, n, &mut ws, &mut out);
                for (k, &i) in picks.iter().enumerate() {
                    assert_eq!(
                        out[k].to_bits(),
                        full[i].to_bits(),
                        "{path:?}: sample {i} in a batch of {size}"
                    );
                }
            }
        });
        assert!(calls > 0, "{path:?}: no kernel ran on it");
    }
}

/// Saves `m` and its optimiser after a train step on a 13-value batch of 8 × 5 into `dir`,
/// loads both back with `load`: equal parameters and optimiser, the files' own bytes when
/// written again, the same forward bits, and one more train step of each gives the same
/// bytes (a resume is bit-exact). A fresh optimiser round-trips too.
pub fn assert_checkpoint_round_trip<N>(
    mut m: N,
    load: fn(&std::path::Path) -> N,
    dir: &std::path::Path,
) where
    N: herd_nn::ValueNet + PartialEq + std::fmt::Debug,
{
    use herd_nn::{Sgd, Workspace};
    let path = dir.join("model.safetensors");
    let opath = dir.join("opt.safetensors");
    let mut opt = Sgd::new(0.001, 0.9);
    let mut ws = Workspace::new();
    let (x, y) = (batch(8, 5, 13, 42), targets(8, 43));
    m.train_step(&x, 8, 5, &y, &mut opt, &mut ws);
    m.save(&path).unwrap();
    m.save_optimizer(&opt, &opath).unwrap();
    let mut m2 = load(&path);
    assert_eq!(m, m2);
    assert_eq!(m2.to_bytes(), std::fs::read(&path).unwrap());
    let (mut o1, mut o2) = (vec![0.0; 8], vec![0.0; 8]);
    m.forward(&x, 8, 5, &mut ws, &mut o1);
    m2.forward(&x, 8, 5, &mut Workspace::new(), &mut o2);
    assert_eq!(
        o1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        o2.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    let mut opt2 = m2.load_optimizer(&opath).unwrap();
    assert_eq!(opt, opt2);
    assert_eq!(m2.optimizer_to_bytes(&opt2), std::fs::read(&opath).unwrap());
    m.train_step(&x, 8, 5, &y, &mut opt, &mut ws);
    m2.train_step(&x, 8, 5, &y, &mut opt2, &mut Workspace::new());
    assert_eq!(m.to_bytes(), m2.to_bytes());
    assert_eq!(opt, opt2);
    let fresh = Sgd::new(0.1, 0.5);
    let bytes = m.optimizer_to_bytes(&fresh);
    assert_eq!(m.optimizer_from_bytes(&bytes, "mem").unwrap(), fresh);
}

/// Two train steps and a forward of the network `make()` builds give the same bits on every
/// kernel path the CPU has (so on machines with and without AVX-512), each path exercised.
pub fn assert_same_bits_on_every_path(make: impl Fn() -> Box<dyn herd_nn::ValueNet>) {
    use herd_nn::kernel::{KernelPath, on_path, supported};
    use herd_nn::{Sgd, Workspace};
    let run = |path: KernelPath| {
        let (out, calls) = on_path(path, || {
            let mut m = make();
            let mut opt = Sgd::new(0.001, 0.9);
            let mut ws = Workspace::new();
            let (x, y) = (batch(20, 5, 13, 72), targets(20, 73));
            for _ in 0..2 {
                m.train_step(&x, 20, 5, &y, &mut opt, &mut ws);
            }
            let mut out = vec![0.0; 9];
            m.forward(&batch(9, 3, 13, 74), 9, 3, &mut ws, &mut out);
            (
                m.to_bytes(),
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            )
        });
        assert!(calls > 0, "{path:?}: no kernel ran on it");
        out
    };
    let reference = run(KernelPath::Scalar);
    for p in [KernelPath::Avx2Fma, KernelPath::Avx512] {
        if supported(p) {
            assert!(run(p) == reference, "{p:?} differs from the scalar path");
        }
    }
}
