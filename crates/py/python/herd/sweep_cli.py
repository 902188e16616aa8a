"""``herd-sweep``: the sweeps of ``herd.sweep`` from the shell.

    herd-sweep table1 --seeds 5 --storage /shared/sweeps [--address auto]
    herd-sweep crowdnav --seeds 3 --storage /shared/sweeps
    herd-sweep ppo --only paper,sarl-dsrnn --seeds 3 --storage /shared/sweeps
    herd-sweep search configs/rl-her-cl.toml --param train.rl_learning_rate=loguniform:1e-4:1e-2 \\
        --param train.her=choice:true,false --samples 8 --storage /shared/sweeps

``--param FIELD=KIND:ARGS`` with KIND one of ``loguniform:LO:HI``, ``uniform:LO:HI``,
``randint:LO:HI``, ``choice:A,B,…`` (values read as JSON: numbers, true/false, "strings").
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def _sets(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"herd-sweep: --set {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _domain(spec: str) -> tuple[str, Any]:
    from ray import tune

    field, _, rest = spec.partition("=")
    kind, _, args = rest.partition(":")
    kinds = {"loguniform": tune.loguniform, "uniform": tune.uniform, "randint": tune.randint}
    try:
        if kind in kinds:
            lo, hi = (json.loads(x) for x in args.split(":"))
            return field, kinds[kind](lo, hi)
        if kind == "choice":
            return field, tune.choice([json.loads(x) for x in args.split(",")])
    except (ValueError, TypeError):
        pass
    raise SystemExit(
        f"herd-sweep: --param {spec!r}: expected FIELD=loguniform:LO:HI, uniform:LO:HI, randint:LO:HI or choice:A,B"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="herd-sweep", description="herd's sweeps on Ray Tune")
    sub = ap.add_subparsers(dest="what", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--storage", default="runs/sweeps", help="experiment storage (shared by all nodes)")
    common.add_argument("--name", help="experiment name [default: the table, or 'search']")
    common.add_argument("--address", help="a running Ray cluster ('auto'); default: a local Ray")
    common.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    common.add_argument("--cpus-per-trial", type=float, default=1)
    common.add_argument("--max-failures", type=int, default=3)
    common.add_argument("--resume", action="store_true", help="continue an interrupted experiment")
    for table in ("table1", "crowdnav", "ppo"):
        t = sub.add_parser(table, parents=[common], help=f"the {table} table over seeds")
        t.add_argument("--seeds", type=int, default=3)
        t.add_argument("--episodes", type=int)
        t.add_argument("--only", help="comma-separated recipes")
    s = sub.add_parser("search", parents=[common], help="a Tune search over config fields, with ASHA")
    s.add_argument("config", help="the run's TOML file")
    s.add_argument("--param", action="append", default=[], metavar="FIELD=KIND:ARGS")
    s.add_argument("--samples", type=int, default=8)
    s.add_argument("--no-asha", action="store_true")
    s.add_argument("--grace-period", type=int, default=2, help="validations before ASHA may stop a trial")
    args = ap.parse_args(argv)

    from . import sweep as sw

    overrides = _sets(args.sets)
    if args.what == "search":
        if not args.param:
            raise SystemExit("herd-sweep search: give at least one --param")
        space = dict(_domain(p) for p in args.param)
        results = sw.search(
            args.config, space, args.samples, args.storage, args.name or "search", overrides,
            asha=not args.no_asha, grace_period=args.grace_period, max_failures=args.max_failures,
            cpus_per_trial=args.cpus_per_trial, address=args.address, resume=args.resume,
        )
        best = results.get_best_result()
        reported, config = best.metrics or {}, best.config or {}  # None for a trial that reported nothing
        metrics = {k: v for k, v in reported.items() if k.startswith(("val_", "test_"))}
        summary = {"best": config.get("search"), "trial": reported.get("trial_id"), "metrics": metrics}
        print(json.dumps(summary, indent=1, default=str))
        return 0
    md = sw.sweep(
        args.what, args.seeds, args.storage, args.name, args.only.split(",") if args.only else None,
        args.episodes, overrides, args.cpus_per_trial, args.max_failures, args.address, args.resume,
    )
    print(md, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
