"""Sweeps on Ray Tune: Table I, the policy-family comparison and hyper-parameter searches as
trials, on a laptop (a local Ray) or a cluster (``ray start --head`` plus workers sharing one
storage path). Needs the ``ray`` extra: ``pip install "./crates/py[ray]"``.

Every trial is one herd training run (``herd.train``) in its own run folder under
``STORAGE/NAME/runs/`` (``<recipe>-seed<K>`` for a table, the trial id for a search), one CPU
each by default. After every validation it reports the validation metrics to Tune and hands
Tune the run folder as its checkpoint. A trial whose worker dies is restarted by Tune
(``max_failures``) and resumes from its run folder — or, on a node that cannot see it, from
Tune's checkpoint — ending with the same bytes as a run that never stopped. An interrupted
experiment continues with ``resume=True`` (``Tuner.restore``). The run folder's lease refuses
a second trainer of one folder, so a restarted trial cannot race the worker it replaces.

A finished table sweep writes ``herd reproduce``'s report (``table1.md``, ``table1.json``,
``figures/``) with the same library code (``herd_report``).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import ray
from ray import tune

from . import _herd
from .run import _flatten

__all__ = ["search", "sweep", "train_trial"]


def _trial_config(config: Mapping[str, Any]) -> tuple[str, str, list[str]]:
    """The trial's run folder, base TOML and ``key=value`` overrides."""
    sets = list(config.get("sets", []))
    if "recipe" in config:
        text = _herd.reproduce_config(
            config["table"], config["recipe"], int(config["seed"]), config.get("episodes"), sets
        )
        return os.path.join(config["out"], f"{config['recipe']}-seed{int(config['seed'])}"), text, []
    trial = tune.get_context().get_trial_id() or "trial"
    search = _flatten(config.get("search", {}))
    return os.path.join(config["out"], trial), config["config_text"], sets + search


def _restore_from_tune(run_dir: str) -> None:
    """A trial restarted where its run folder is missing continues from Tune's checkpoint."""
    checkpoint = tune.get_checkpoint()
    if checkpoint is not None and not os.path.exists(os.path.join(run_dir, "config.toml")):
        with checkpoint.as_directory() as d:
            shutil.copytree(d, run_dir, dirs_exist_ok=True)


def _val_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """Tune's metrics of one validation (a progress event's metrics or a ``val.csv`` row)."""
    time_ = row["nav_time"]
    return {
        "val_success": float(row["success_rate"]),
        "val_collision": float(row["collision_rate"]),
        "val_time": float(time_) if time_ not in (None, "") else float("nan"),
    }


#: The columns of ``val.csv`` that :func:`_val_metrics` reads.
VAL_COLUMNS = ("success_rate", "collision_rate", "nav_time")


def _read_val(path: str) -> list[dict[str, str]]:
    """The rows of a run's ``val.csv`` (a value or a PPO run's), its header checked against
    the Rust schema (``_herd.log_columns()``)."""
    schemas = [files["val.csv"] for files in _herd.log_columns().values()]
    with open(path) as f:
        reader = csv.DictReader(f)
        if reader.fieldnames not in schemas:
            expected = " or ".join(",".join(c) for c in schemas)
            raise ValueError(f"{path}: header {reader.fieldnames} is not a herd run's val.csv (expected {expected})")
        return list(reader)


def _final(run_dir: str) -> dict[str, Any]:
    """The last validation (so that searches see their metric at the end too) and the test."""
    last = _read_val(os.path.join(run_dir, "val.csv"))[-1]
    with open(os.path.join(run_dir, "test.json")) as f:
        test = json.load(f)
    return _val_metrics(last) | {f"test_{k}": v for k, v in test.items() if v is not None} | {"done": True}


def train_trial(config: dict[str, Any], on_progress: Callable[[dict[str, Any]], Any] | None = None) -> None:
    """Tune's function trainable: one herd run, reporting each validation (``val_success``,
    ``val_collision``, ``val_time``, ``stage``, ``episode``) with the run folder as checkpoint,
    and the test metrics (``test_success_rate``, …) at the end. ``on_progress`` also sees
    every progress event."""
    run_dir, text, sets = _trial_config(config)
    _restore_from_tune(run_dir)
    if os.path.exists(os.path.join(run_dir, "test.json")):
        tune.report(_final(run_dir))
        return

    def report(p: dict[str, Any]) -> None:
        if on_progress is not None:
            on_progress(p)
        if p["event"] == "validation":
            metrics = _val_metrics(p["metrics"]) | {"stage": p["stage"], "episode": p["episode"]}
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(run_dir))

    resume = os.path.exists(os.path.join(run_dir, "config.toml"))
    _herd.train(None, sets, run_dir, resume, False, report, text)
    tune.report(_final(run_dir))


def _init(address: str | None) -> None:
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False, include_dashboard=False)


def _tuner(
    trainable: Callable[..., Any],
    param_space: dict[str, Any],
    path: str,
    storage: str,
    name: str,
    resume: bool,
    max_failures: int,
    tune_config: tune.TuneConfig | None = None,
) -> tune.Tuner:
    if resume and tune.Tuner.can_restore(path):
        return tune.Tuner.restore(path, trainable, resume_errored=True, param_space=param_space)
    run_config = tune.RunConfig(
        name=name,
        storage_path=storage,
        failure_config=tune.FailureConfig(max_failures=max_failures),
        checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
        verbose=0,
    )
    return tune.Tuner(trainable, param_space=param_space, run_config=run_config, tune_config=tune_config)


def sweep(
    table: str = "table1",
    seeds: int = 3,
    storage: str | os.PathLike[str] = "runs/sweeps",
    name: str | None = None,
    recipes: Sequence[str] | None = None,
    episodes: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    cpus_per_trial: float = 1,
    max_failures: int = 3,
    address: str | None = None,
    resume: bool = False,
    trainable: Callable[[dict[str, Any]], None] | None = None,
) -> str:
    """Every recipe of ``table`` (``"table1"``, ``"crowdnav"`` or ``"ppo"``; ``recipes`` selects) × seeds
    ``0..seeds`` as Tune trials; returns the markdown table, written with its JSON and figures
    to ``STORAGE/NAME/runs``. ``episodes`` and ``overrides`` are ``herd reproduce``'s
    ``--episodes`` and ``--set``; ``address`` a running cluster (``"auto"``); ``resume``
    continues an interrupted experiment of the same name."""
    names = _herd.recipes(table)
    chosen = list(recipes) if recipes else names
    for r in chosen:
        if r not in names:
            raise ValueError(f"recipe {r!r} is not in {table} (allowed: {', '.join(names)})")
    storage = os.path.abspath(os.fspath(storage))
    name = name or table
    out = os.path.join(storage, name, "runs")
    sets = _flatten(overrides or {})
    param_space = {
        "table": table,
        "recipe": tune.grid_search(chosen),
        "seed": tune.grid_search(list(range(seeds))),
        "episodes": episodes,
        "sets": sets,
        "out": out,
    }
    _init(address)
    fn = tune.with_resources(trainable or train_trial, {"cpu": cpus_per_trial})
    tuner = _tuner(fn, param_space, os.path.join(storage, name), storage, name, resume, max_failures)
    results = tuner.fit()
    if results.errors:
        raise RuntimeError(f"{len(results.errors)} trial(s) failed; first: {results.errors[0]}")
    only = chosen if recipes else []
    return _herd.write_report(table, out, seeds, episodes, only, sets)


def search(
    config: str | os.PathLike[str],
    param_space: Mapping[str, Any],
    num_samples: int = 8,
    storage: str | os.PathLike[str] = "runs/sweeps",
    name: str = "search",
    overrides: Mapping[str, Any] | None = None,
    asha: bool = True,
    grace_period: int = 2,
    max_failures: int = 3,
    cpus_per_trial: float = 1,
    address: str | None = None,
    resume: bool = False,
) -> tune.ResultGrid:
    """A Tune search over config fields of the run ``config`` (a TOML path), e.g.
    ``{"train.rl_learning_rate": tune.loguniform(1e-4, 1e-2), "train.her": tune.choice([True,
    False])}``, maximising validation success; with ``asha``, ASHA stops the trials that
    trail after ``grace_period`` validations. Returns Tune's results (``get_best_result()``)."""
    with open(config) as f:
        text = f.read()
    storage = os.path.abspath(os.fspath(storage))
    space = {
        "config_text": text,
        "sets": _flatten(overrides or {}),
        "search": dict(param_space),
        "out": os.path.join(storage, name, "runs"),
    }
    scheduler = None
    if asha:
        from ray.tune.schedulers import ASHAScheduler

        scheduler = ASHAScheduler(grace_period=grace_period, reduction_factor=2, max_t=10_000)
    tune_config = tune.TuneConfig(metric="val_success", mode="max", num_samples=num_samples, scheduler=scheduler)
    _init(address)
    fn = tune.with_resources(train_trial, {"cpu": cpus_per_trial})
    path = os.path.join(storage, name)
    return _tuner(fn, space, path, storage, name, resume, max_failures, tune_config).fit()
