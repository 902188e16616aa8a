"""herd's PPO networks against PyTorch on one CPU core, side by side (issue 20, "Speed").

A manual benchmark: not run by CI or scripts/test (torch is several GB). Run it through
`scripts/bench-torch`, which makes the venv with torch and builds herd's side; by hand:

    OMP_NUM_THREADS=1 target/venv-torch/bin/python scripts/bench_torch.py \
        --herd target/release/examples/torch_compare [--reps 5] [--min-ms 300] [--json OUT]

Every workload is at PROTOCOLS.md's sizes (the cases are described in
`crates/nn/examples/torch_compare.rs`, herd's side): the MLP actor-critic of
`herd_learn::ppo` (obs 38, 64-64 tanh, Gaussian mean 2 + value), DS-RNN's spatial edge RNN
(Linear(2, 64)+ReLU → GRU 64→256) and its attention sizes (1 query over 5 keys, 256 → 64),
CrowdNav++'s human self-attention (8 heads, 512, 20 humans, 5 masked), HEIGHT's lidar
Conv1d stack on 180 rays. Each in two modes: `fwd`, one forward at the rollout's batch
(torch under `inference_mode`, modules in eval mode: its fastest path, as a rollout runs it;
herd's forward always keeps its caches), and `upd`, one PPO minibatch (zero grads, forward,
backward of a given ∂L/∂output, `clip_grad_norm_(0.5)`, `Adam(lr 4e-5, eps 1e-5)` step; the
PPO loss itself is the learner's and left out on both sides). Inputs that come from an
upstream network in the real model (the attentions') require grad in torch, as herd's layers
always return ∂L/∂input; observations (MLP, edge RNN, lidar) do not. torch's recurrent case
uses `nn.GRU` over the 30-step sequence (DS-RNN's own module), herd its GRU cell's sequence
form (`GruCell::forward_seq` / `backward_seq`, what its DS-RNN network runs).

One thread each: `torch.set_num_threads(1)` with OMP/MKL at 1; herd is single-threaded. The
machine may be shared, so herd and torch alternate case by case, each repeat timing calls for
at least `--min-ms` (mean µs per call), and the best repeat of each side is kept.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np
import torch
from torch import nn

T = 30
LR = 4e-5
MAX_NORM = 0.5

CASES = [
    "mlp/fwd",
    "mlp/upd",
    "dsrnn_edge/fwd",
    "dsrnn_edge/upd",
    "dsrnn_attn/fwd",
    "dsrnn_attn/upd",
    "cnpp_selfattn/fwd",
    "cnpp_selfattn/upd",
    "height_lidar/fwd",
    "height_lidar/upd",
]

DESCRIPTION = {
    "mlp": "MLP actor-critic (obs 38, 64-64 tanh, 2+1 out)",
    "dsrnn_edge": "DS-RNN edge RNN: Linear(2,64)+ReLU → GRU 64→256",
    "dsrnn_attn": "DS-RNN attention sizes: 1 query × 5 keys, 256→64, 1 head",
    "cnpp_selfattn": "CrowdNav++ self-attention: 20 × 512, 8 heads, 5 masked",
    "height_lidar": "HEIGHT lidar: 4 Conv1d + ReLU on 180 rays → Linear(256,64)",
}

BATCH = {
    ("mlp", "fwd"): "12",
    ("mlp", "upd"): "180",
    ("dsrnn_edge", "fwd"): "12×5 rows, 1 step",
    ("dsrnn_edge", "upd"): "6×5 rows × 30 steps",
    ("dsrnn_attn", "fwd"): "12",
    ("dsrnn_attn", "upd"): "180",
    ("cnpp_selfattn", "fwd"): "16",
    ("cnpp_selfattn", "upd"): "240",
    ("height_lidar", "fwd"): "28",
    ("height_lidar", "upd"): "420",
}


def data(n, seed, shape):
    """The values herd's side uses (`data` in torch_compare.rs)."""
    i = np.arange(n, dtype=np.uint64)
    v = ((i * np.uint64(2_654_435_761)) & np.uint64(0xFFFFFFFF)) ^ np.uint64(seed)
    return torch.from_numpy(((v % np.uint64(2000)).astype(np.float32) / 1000.0 - 1.0).reshape(shape))


def tower(inp, out):
    return nn.Sequential(nn.Linear(inp, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, out))


class Attention(nn.Module):
    """herd's MultiHeadAttention, written in torch: q/k/v/out projections, masked softmax."""

    def __init__(self, q_dim, kv_dim, embed, heads):
        super().__init__()
        self.h, self.e = heads, embed
        self.q, self.k = nn.Linear(q_dim, embed), nn.Linear(kv_dim, embed)
        self.v, self.o = nn.Linear(kv_dim, embed), nn.Linear(embed, embed)

    def forward(self, query, kv, key_padding_mask):
        b, lq, lk, d = query.shape[0], query.shape[1], kv.shape[1], self.e // self.h
        q = self.q(query).view(b, lq, self.h, d).transpose(1, 2)
        k = self.k(kv).view(b, lk, self.h, d).transpose(1, 2)
        v = self.v(kv).view(b, lk, self.h, d).transpose(1, 2)
        s = (q @ k.transpose(-1, -2)) / d**0.5
        s = s.masked_fill(key_padding_mask[:, None, None, :], float("-inf"))
        c = (torch.softmax(s, dim=-1) @ v).transpose(1, 2).reshape(b, lq, self.e)
        return self.o(c)


def make_case(name):
    """(modules, forward closure returning the outputs, their ∂L/∂output, batch of inputs)."""
    net, mode = name.split("/")
    upd = mode == "upd"
    torch.manual_seed(0)
    if net == "mlp":
        b = 180 if upd else 12
        actor, critic = tower(38, 2), tower(38, 1)
        x = data(b * 38, 1, (b, 38))
        grads = [data(b * 2, 2, (b, 2)), data(b, 3, (b, 1))]
        return [actor, critic], lambda: [actor(x), critic(x)], grads
    if net == "dsrnn_edge":
        rows, steps = (30, T) if upd else (60, 1)
        embed = nn.Sequential(nn.Linear(2, 64), nn.ReLU())
        gru = nn.GRU(64, 256)
        x = data(steps * rows * 2, 4, (steps, rows, 2))
        h0 = data(rows * 256, 5, (1, rows, 256))
        grads = [data(steps * rows * 256, 6, (steps, rows, 256))]
        return [embed, gru], lambda: [gru(embed(x), h0)[0]], grads
    if net == "dsrnn_attn":
        b = 180 if upd else 12
        att = Attention(256, 256, 64, 1)
        q = data(b * 256, 7, (b, 1, 256)).requires_grad_(upd)
        kv = data(b * 5 * 256, 8, (b, 5, 256)).requires_grad_(upd)
        pad = torch.zeros(b, 5, dtype=torch.bool)
        grads = [data(b * 64, 9, (b, 1, 64))]
        return [att], lambda: [att(q, kv, pad)], grads
    if net == "cnpp_selfattn":
        b = 240 if upd else 16
        att = nn.MultiheadAttention(512, 8, batch_first=True)
        x = data(b * 20 * 512, 7, (b, 20, 512)).requires_grad_(upd)
        pad = (torch.arange(20) >= 15).expand(b, 20).contiguous()
        grads = [data(b * 20 * 512, 9, (b, 20, 512))]
        return [att], lambda: [att(x, x, x, key_padding_mask=pad, need_weights=False)[0]], grads
    if net == "height_lidar":
        b = 420 if upd else 28
        layers, ch = [], 1
        for out, k in [(16, 10), (32, 5), (32, 5), (32, 5)]:
            layers += [nn.Conv1d(ch, out, k, stride=2), nn.ReLU()]
            ch = out
        lidar = nn.Sequential(*layers, nn.Flatten(), nn.Linear(256, 64), nn.ReLU())
        x = data(b * 180, 10, (b, 1, 180))
        grads = [data(b * 64, 11, (b, 64))]
        return [lidar], lambda: [lidar(x)], grads
    raise SystemExit(f"bench_torch: unknown case {name!r}")


def torch_step(name):
    """One call of the case, as a closure."""
    mods, fwd, grads = make_case(name)
    if name.endswith("/fwd"):
        for m in mods:
            m.eval()

        def run():
            with torch.inference_mode():
                fwd()

        return run
    params = [p for m in mods for p in m.parameters()]
    opt = torch.optim.Adam(params, lr=LR, eps=1e-5)

    def run():
        opt.zero_grad(set_to_none=True)
        torch.autograd.backward(fwd(), grads)
        nn.utils.clip_grad_norm_(params, MAX_NORM)
        opt.step()

    return run


def time_torch(run, min_ms):
    run()
    run()
    n, start = 0, time.perf_counter()
    while n < 3 or (time.perf_counter() - start) * 1e3 < min_ms:
        run()
        n += 1
    return (time.perf_counter() - start) * 1e6 / n


def time_herd(herd, name, min_ms):
    out = subprocess.run([herd, str(min_ms), name], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["us"]


def table(best):
    lines = [
        "| workload | batch | herd µs | torch µs | torch / herd |",
        "|---|---|---|---|---|",
    ]
    for name in best:
        net, mode = name.split("/")
        h, t = best[name]["herd_us"], best[name]["torch_us"]
        what = f"{DESCRIPTION[net]}, {'forward' if mode == 'fwd' else 'update (fwd+bwd+clip+Adam)'}"
        lines.append(f"| {what} | {BATCH[(net, mode)]} | {h:,.1f} | {t:,.1f} | {t / h:.2f}× |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--herd", required=True, help="herd's side: target/release/examples/torch_compare")
    ap.add_argument("--reps", type=int, default=5, help="repeats per side and case (best kept)")
    ap.add_argument("--min-ms", type=float, default=300.0, help="time per repeat (ms)")
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated NET/MODE list")
    ap.add_argument("--json", help="write the numbers here")
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    cases = a.cases.split(",")
    runs = {c: torch_step(c) for c in cases}
    samples = {c: {"herd_us": [], "torch_us": []} for c in cases}
    load = [os.getloadavg()]
    for rep in range(a.reps):
        for c in cases:
            samples[c]["herd_us"].append(time_herd(a.herd, c, a.min_ms))
            samples[c]["torch_us"].append(time_torch(runs[c], a.min_ms))
        load.append(os.getloadavg())
        print(f"repeat {rep + 1}/{a.reps} done, load {load[-1][0]:.2f}", file=sys.stderr)
    best = {
        c: {
            "herd_us": min(s["herd_us"]),
            "torch_us": min(s["torch_us"]),
            "herd_samples_us": s["herd_us"],
            "torch_samples_us": s["torch_us"],
        }
        for c, s in samples.items()
    }
    for b in best.values():
        b["torch_over_herd"] = b["torch_us"] / b["herd_us"]
    md = table(best)
    print(md)
    if a.json:
        out = {
            "cases": best,
            "reps": a.reps,
            "min_ms": a.min_ms,
            "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "python": platform.python_version(),
            "cpu": platform.processor() or platform.machine(),
            "loadavg_per_repeat": load,
            "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "table_md": md,
        }
        with open(a.json + ".tmp", "w") as f:
            json.dump(out, f, indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
