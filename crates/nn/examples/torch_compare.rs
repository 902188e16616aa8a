//! herd's side of `scripts/bench-torch`: the PPO networks' pieces at PROTOCOLS.md's sizes
//! through `herd_nn::layers`, one thread, timed in-process; one JSON line per case on stdout.
//!
//! `cargo run --release -p herd-nn --example torch_compare -- MIN_MS CASE...`
//!
//! Each CASE is `NET/MODE`, MODE `fwd` (one forward at the rollout's batch, caches kept as
//! herd always does) or `upd` (one PPO minibatch: zero the gradients, forward, backward of
//! a given `∂L/∂output`, `clip_grad_norm(0.5)`, one Adam step; the loss is the learner's
//! and left out on both sides). NET:
//!
//! * `mlp` — `herd_learn::ppo`'s `MlpActorCritic` in the paper's world: obs 38 (8 robot +
//!   5 humans × 6), actor 38→64→64→2 and critic 38→64→64→1, tanh; rollout batch 12 worlds,
//!   minibatch 180 (12 × 30 / 2).
//! * `dsrnn_edge` — DS-RNN's spatial edge RNN: Linear(2, 64)+ReLU → GRU cell(64, 256);
//!   forward: one step of 12 worlds × 5 edges (60 rows); update: 6 worlds × 5 edges over a
//!   30-step sequence (the embedding on all 900 rows at once, the GRU over the sequence with
//!   `GruCell::forward_seq` / `backward_seq`, as `learn::ppo`'s networks run it: one GEMM for
//!   every step's input projection and weight gradients, the recurrence per step).
//! * `dsrnn_attn` — herd's `MultiHeadAttention` at DS-RNN's attention sizes: 1 query (the
//!   temporal edge, 256) over 5 keys (the spatial edges, 256), embed 64, 1 head, q/k/v/out
//!   projections (DS-RNN itself sums the unprojected 256-d values: this is herd's general
//!   layer, not DS-RNN's exact module); batch 12, minibatch 180.
//! * `cnpp_selfattn` — CrowdNav++'s human–human self-attention: 20 humans × 512, 8 heads,
//!   keys 15..20 masked; batch 16 worlds, minibatch 240 (16 × 30 / 2).
//! * `height_lidar` — HEIGHT's lidar stack on 180 rays: Conv1d 1→16 (k10 s2), 16→32,
//!   32→32, 32→32 (k5 s2), each + ReLU, → Linear(256, 64)+ReLU; batch 28, minibatch 420.
//!
//! Timing: two warm-up calls, then calls until `MIN_MS` have passed (at least 3); the mean
//! per call in µs. The script takes the best of several such repeats.

use herd_nn::adam::{Adam, clip_grad_norm};
use herd_nn::layers::{
    Conv1d, GruCell, Layer, Linear, MultiHeadAttention, ParamGrad, Params, Relu, Tanh,
    backward_all, forward_all,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Instant;

/// The `herd` binary's allocator, so that herd's side is timed as it trains.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// PROTOCOLS.md's PPO: clip the gradient's global norm at 0.5.
const MAX_NORM: f32 = 0.5;
/// DS-RNN's learning rate.
const LR: f32 = 4e-5;
/// Steps per PPO sequence.
const T: usize = 30;

/// Deterministic values in `[-1, 1)`; `scripts/bench_torch.py` makes the same.
fn data(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| (((i as u32).wrapping_mul(2_654_435_761) ^ seed) % 2000) as f32 / 1000.0 - 1.0)
        .collect()
}

/// Mean µs per call of `f` and the calls made.
fn time(min_ms: f64, f: &mut dyn FnMut()) -> (f64, usize) {
    f();
    f();
    let start = Instant::now();
    let mut n = 0;
    while n < 3 || start.elapsed().as_secs_f64() * 1e3 < min_ms {
        f();
        n += 1;
    }
    (start.elapsed().as_secs_f64() * 1e6 / n as f64, n)
}

fn params(layers: &mut [Box<dyn Layer>]) -> Vec<ParamGrad<'_>> {
    layers
        .iter_mut()
        .flat_map(|l| l.params_and_grads())
        .collect()
}

fn step(adam: &mut Adam, mut ps: Vec<ParamGrad<'_>>) {
    clip_grad_norm(&mut ps, MAX_NORM);
    adam.step(&mut ps);
}

fn tower(inp: usize, out: usize, rng: &mut ChaCha8Rng) -> Vec<Box<dyn Layer>> {
    vec![
        Box::new(Linear::from_rng(inp, 64, rng)),
        Box::new(Tanh::new(64)),
        Box::new(Linear::from_rng(64, 64, rng)),
        Box::new(Tanh::new(64)),
        Box::new(Linear::from_rng(64, out, rng)),
    ]
}

fn mlp(upd: bool) -> Box<dyn FnMut()> {
    let (obs, b) = (38, if upd { 180 } else { 12 });
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut actor = tower(obs, 2, &mut rng);
    let mut critic = tower(obs, 1, &mut rng);
    let x = data(b * obs, 1);
    let (dh, dv) = (data(b * 2, 2), data(b, 3));
    let mut adam = Adam::new(LR);
    Box::new(move || {
        if !upd {
            black_box(forward_all(&mut actor, &x, b));
            black_box(forward_all(&mut critic, &x, b));
            return;
        }
        actor
            .iter_mut()
            .chain(critic.iter_mut())
            .for_each(|l| l.zero_grad());
        black_box(forward_all(&mut actor, &x, b));
        black_box(forward_all(&mut critic, &x, b));
        black_box(backward_all(&mut actor, &dh));
        black_box(backward_all(&mut critic, &dv));
        let mut ps = params(&mut actor);
        ps.extend(params(&mut critic));
        step(&mut adam, ps);
    })
}

fn dsrnn_edge(upd: bool) -> Box<dyn FnMut()> {
    let (rows, steps) = if upd { (6 * 5, T) } else { (12 * 5, 1) };
    let (e, hd) = (64, 256);
    let mut embed: Vec<Box<dyn Layer>> =
        vec![Box::new(Linear::new(2, e, 1)), Box::new(Relu::new(e))];
    let mut gru = GruCell::new(e, hd, 2);
    let x = data(steps * rows * 2, 4);
    let h0 = data(rows * hd, 5);
    let dout = data(steps * rows * hd, 6);
    let mut adam = Adam::new(LR);
    Box::new(move || {
        if upd {
            embed.iter_mut().for_each(|l| l.zero_grad());
            gru.zero_grad();
        }
        let xe = forward_all(&mut embed, &x, steps * rows);
        let mut h = h0.clone();
        // The whole sequence at once, as `learn::ppo`'s recurrent networks run it.
        let (out, caches) = gru.forward_seq(&xe, &mut h, steps, |_, _| {});
        black_box(&out);
        if !upd {
            return;
        }
        let dxe = gru.backward_seq(&caches, &dout, |_, _| {});
        black_box(backward_all(&mut embed, &dxe));
        let mut ps = params(&mut embed);
        ps.extend(gru.params_and_grads());
        step(&mut adam, ps);
    })
}

/// One attention case: `lq` queries of `q_dim` over `lk` keys of `kv_dim`, `valid` keys
/// unmasked; self-attention when `lq == lk` and `q_dim == kv_dim` uses one input.
struct AttnCase {
    q_dim: usize,
    embed: usize,
    heads: usize,
    lq: usize,
    lk: usize,
    valid: usize,
    batch: usize,
}

fn attention(c: AttnCase, upd: bool) -> Box<dyn FnMut()> {
    let AttnCase {
        q_dim,
        embed,
        heads,
        lq,
        lk,
        valid,
        batch: b,
    } = c;
    let mut att = MultiHeadAttention::new(q_dim, q_dim, embed, heads, 1);
    let q = data(b * lq * q_dim, 7);
    let kv = if lq == lk {
        q.clone()
    } else {
        data(b * lk * q_dim, 8)
    };
    let mask: Vec<bool> = (0..b * lk).map(|i| i % lk < valid).collect();
    let dy = data(b * lq * embed, 9);
    let mut adam = Adam::new(LR);
    Box::new(move || {
        if !upd {
            black_box(att.forward(&q, &kv, &mask, b, lq, lk));
            return;
        }
        att.zero_grad();
        black_box(att.forward(&q, &kv, &mask, b, lq, lk));
        black_box(att.backward(&dy));
        step(&mut adam, att.params_and_grads());
    })
}

fn height_lidar(upd: bool) -> Box<dyn FnMut()> {
    let b = if upd { 420 } else { 28 };
    let mut net: Vec<Box<dyn Layer>> = Vec::new();
    let (mut ch, mut len) = (1, 180);
    for (i, (out, k)) in [(16, 10), (32, 5), (32, 5), (32, 5)]
        .into_iter()
        .enumerate()
    {
        let conv = Conv1d::new(ch, out, k, 2, 0, false, len, i as u64 + 1);
        len = conv.len_out();
        ch = out;
        net.push(Box::new(conv));
        net.push(Box::new(Relu::new(ch * len)));
    }
    assert_eq!(ch * len, 256, "HEIGHT's lidar stack flattens to 256");
    net.push(Box::new(Linear::new(256, 64, 9)));
    net.push(Box::new(Relu::new(64)));
    let x = data(b * 180, 10);
    let dy = data(b * 64, 11);
    let mut adam = Adam::new(LR);
    Box::new(move || {
        if !upd {
            black_box(forward_all(&mut net, &x, b));
            return;
        }
        net.iter_mut().for_each(|l| l.zero_grad());
        black_box(forward_all(&mut net, &x, b));
        black_box(backward_all(&mut net, &dy));
        step(&mut adam, params(&mut net));
    })
}

fn case(name: &str) -> Option<Box<dyn FnMut()>> {
    let (net, mode) = name.split_once('/')?;
    let upd = match mode {
        "fwd" => false,
        "upd" => true,
        _ => return None,
    };
    let (dsrnn_b, cnpp_b) = if upd { (180, 240) } else { (12, 16) };
    Some(match net {
        "mlp" => mlp(upd),
        "dsrnn_edge" => dsrnn_edge(upd),
        "dsrnn_attn" => attention(
            AttnCase {
                q_dim: 256,
                embed: 64,
                heads: 1,
                lq: 1,
                lk: 5,
                valid: 5,
                batch: dsrnn_b,
            },
            upd,
        ),
        "cnpp_selfattn" => attention(
            AttnCase {
                q_dim: 512,
                embed: 512,
                heads: 8,
                lq: 20,
                lk: 20,
                valid: 15,
                batch: cnpp_b,
            },
            upd,
        ),
        "height_lidar" => height_lidar(upd),
        _ => return None,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: torch_compare MIN_MS NET/{fwd,upd}... (NET: mlp, dsrnn_edge, dsrnn_attn, cnpp_selfattn, height_lidar)";
    let Some(min_ms) = args.first().and_then(|a| a.parse::<f64>().ok()) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    for name in &args[1..] {
        let Some(mut f) = case(name) else {
            eprintln!("torch_compare: unknown case {name:?}; {usage}");
            std::process::exit(2);
        };
        let (us, iters) = time(min_ms, &mut *f);
        println!("{{\"case\":\"{name}\",\"us\":{us:.3},\"iters\":{iters}}}");
    }
}
