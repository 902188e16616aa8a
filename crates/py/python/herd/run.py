"""``herd.train`` and ``herd.test``: ``herd train`` and ``herd test`` as functions, running in
Rust with the GIL released; the same run folders, bytes and numbers as the CLI."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from . import _herd


def _flatten(overrides: Mapping[str, Any], prefix: str = "") -> list[str]:
    """``{"train": {"episodes": 200}}`` or ``{"train.episodes": 200}`` → ``["train.episodes=200"]``."""
    sets = []
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise TypeError(f"config keys must be strings, not {key!r}")
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            sets.extend(_flatten(value, name + "."))
        else:
            try:
                sets.append(f"{name}={json.dumps(value, allow_nan=False)}")
            except (TypeError, ValueError):
                raise ValueError(f"config {name} = {value!r}: only numbers, strings, bools and lists of them") from None
    return sets


def train(
    config: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    out: str | os.PathLike[str] | None = None,
    *,
    overrides: Mapping[str, Any] | None = None,
    resume: bool = False,
    quick: bool = False,
    on_progress: Callable[[dict[str, Any]], Any] | None = None,
) -> dict[str, Any]:
    """Trains a run and tests it on the test cases; returns the test metrics.

    ``config``: a TOML path (``configs/rl-her-cl.toml``), or a dict of overrides of SPEC's
    defaults (``{"train": {"episodes": 200}}``); ``overrides`` adds ``--set``s to a path.
    ``out``: the run folder (default ``runs/<config name>``). ``on_progress`` gets one dict
    per event (``event``: init, imitation, episode, validation, testing; a PPO run's
    ``train.algorithm = "ppo"``: update, validation, testing; the fields are listed in
    ``_herd.pyi``). Ctrl-C stops at the end of the episode (PPO: update) in progress after
    writing a checkpoint, then raises KeyboardInterrupt;
    ``resume=True`` continues it to the same bytes as a run that never stopped.
    """
    sets = _flatten(overrides or {})
    if config is None or isinstance(config, Mapping):
        path, sets = None, _flatten(config or {}) + sets
        name = "run"
    else:
        path = os.fspath(config)
        name = os.path.splitext(os.path.basename(path))[0]
    if on_progress is not None and not callable(on_progress):
        raise TypeError(f"on_progress must be callable, not {type(on_progress).__name__}")
    out = os.fspath(out) if out is not None else os.path.join("runs", name)
    result: dict[str, Any] = json.loads(_herd.train(path, sets, out, resume, quick, on_progress))
    return result


def test(
    run_dir: str | os.PathLike[str],
    episodes: int | None = None,
    first_case: int = 0,
    phase: str = "test",
) -> dict[str, Any]:
    """``herd test --model RUN_DIR --json``: SPEC §8's metrics of a finished run on
    ``episodes`` cases (500 test, 100 val by default) from ``first_case``."""
    for name, v in (("episodes", episodes), ("first_case", first_case)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise ValueError(f"{name}={v!r} must be an integer >= 0")
    result: dict[str, Any] = json.loads(_herd.test(os.fspath(run_dir), episodes, first_case, phase))
    return result


def metrics(episodes: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """``herd test``'s metrics of episode summaries (the envs' ``info["herd"]``)."""
    result: dict[str, Any] = json.loads(_herd.metrics(json.dumps([dict(e) for e in episodes])))
    return result
