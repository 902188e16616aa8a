//! Single-threaded timings of the composable layers (`herd_nn::layers`) at PPO sizes:
//! forward + backward of one batch, the loss gradient supplied (the learner owns it).
//!
//! * `mlp_256x2`: 16 worlds × (Linear 64→256, Tanh, Linear 256→256, Tanh, Linear 256→5).
//! * `gru_128`: one `GruCell` step, 16 worlds, input 64, hidden 128.
//! * `attention_20`: 16 worlds, one query (robot, 64) over 20 keys (humans, 64), 4 heads,
//!   embed 64, 5 keys masked per world.
//! * `adam_mlp`: one Adam step over `mlp_256x2`'s 83,205 parameters.
//!
//! Run: `cargo bench -p herd-nn --bench layers`. Throughput counts GEMM FLOPs
//! (2 × multiply-adds, forward + both backward products), so `item/s` reads as FLOP/s.

use divan::Bencher;
use divan::counter::ItemsCount;
use herd_nn::adam::Adam;
use herd_nn::layers::{
    GruCell, Layer, Linear, MultiHeadAttention, Tanh, backward_all, forward_all,
};

fn main() {
    divan::main();
}

const B: usize = 16;

fn data(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| (((i as u32).wrapping_mul(2_654_435_761) ^ seed) % 2000) as f32 / 1000.0 - 1.0)
        .collect()
}

fn mlp() -> Vec<Box<dyn Layer>> {
    vec![
        Box::new(Linear::new(64, 256, 1)),
        Box::new(Tanh::new(256)),
        Box::new(Linear::new(256, 256, 2)),
        Box::new(Tanh::new(256)),
        Box::new(Linear::new(256, 5, 3)),
    ]
}

#[divan::bench]
fn mlp_256x2(bencher: Bencher) {
    let mut net = mlp();
    let x = data(B * 64, 1);
    let dy = data(B * 5, 2);
    let flops = 3 * 2 * B * (64 * 256 + 256 * 256 + 256 * 5);
    bencher.counter(ItemsCount::new(flops)).bench_local(|| {
        forward_all(&mut net, &x, B);
        backward_all(&mut net, &dy)
    });
}

#[divan::bench]
fn gru_128(bencher: Bencher) {
    let mut g = GruCell::new(64, 128, 1);
    let x = data(B * 64, 3);
    let h = data(B * 128, 4);
    let dh = data(B * 128, 5);
    let flops = 3 * 2 * B * (64 + 128) * 3 * 128;
    bencher.counter(ItemsCount::new(flops)).bench_local(|| {
        let (_, cache) = g.forward(&x, &h, B);
        g.backward(&cache, &dh)
    });
}

#[divan::bench]
fn attention_20(bencher: Bencher) {
    let (lk, e) = (20, 64);
    let mut att = MultiHeadAttention::new(64, 64, e, 4, 1);
    let q = data(B * 64, 6);
    let kv = data(B * lk * 64, 7);
    let mask: Vec<bool> = (0..B * lk).map(|i| i % lk < 15).collect();
    let dy = data(B * e, 8);
    let flops = 3 * 2 * B * (64 * e + 2 * lk * 64 * e + e * e);
    bencher.counter(ItemsCount::new(flops)).bench_local(|| {
        att.forward(&q, &kv, &mask, B, 1, lk);
        att.backward(&dy)
    });
}

#[divan::bench]
fn adam_mlp(bencher: Bencher) {
    let mut net = mlp();
    forward_all(&mut net, &data(B * 64, 1), B);
    backward_all(&mut net, &data(B * 5, 2));
    let mut adam = Adam::new(3e-4);
    bencher.bench_local(|| {
        let mut ps: Vec<_> = net.iter_mut().flat_map(|l| l.params_and_grads()).collect();
        adam.step(&mut ps);
    });
}
