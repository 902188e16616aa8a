//! Single-threaded timings of the SARL network.
//! Run: `cargo bench -p herd-nn`.

use divan::Bencher;
use herd_nn::{Sarl, SarlConfig, Sgd, Workspace};

fn main() {
    divan::main();
}

fn input(b: usize, n: usize) -> Vec<f32> {
    let mut s = 12345u64;
    (0..b * n * 13)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 4.0 - 2.0
        })
        .collect()
}

fn forward(bencher: Bencher, b: usize, n: usize) {
    let m = Sarl::new(&SarlConfig::default(), 1);
    let x = input(b, n);
    let mut ws = Workspace::new();
    let mut out = vec![0.0; b];
    m.forward(&x, b, n, &mut ws, &mut out);
    bencher.bench_local(|| {
        m.forward(divan::black_box(&x), b, n, &mut ws, &mut out);
        divan::black_box(&out);
    });
}

/// 9 candidate actions × 5 humans (one policy decision).
#[divan::bench]
fn forward_b9_n5(bencher: Bencher) {
    forward(bencher, 9, 5);
}

/// 81 actions × 5 humans (CrowdNav's full action space).
#[divan::bench]
fn forward_b81_n5(bencher: Bencher) {
    forward(bencher, 81, 5);
}

/// Forward + backward + SGD-momentum step, batch 100 × 5 humans.
#[divan::bench]
fn train_step_b100_n5(bencher: Bencher) {
    let mut m = Sarl::new(&SarlConfig::default(), 1);
    let (b, n) = (100, 5);
    let x = input(b, n);
    let y: Vec<f32> = (0..b).map(|i| (i as f32 * 0.01).sin()).collect();
    let mut opt = Sgd::new(1e-4, 0.9);
    let mut ws = Workspace::new();
    m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    bencher.bench_local(|| {
        divan::black_box(m.train_step(divan::black_box(&x), b, n, &y, &mut opt, &mut ws));
    });
}
