"""A crowd stepped alone by a human motion model, in PySocialForce's conventions.

:func:`rollout` takes the arrays ``pysocialforce.Simulator`` takes and returns every step's
positions and velocities, so the two compare directly (herd's tests do: to 1e-6 relative over
100 steps of stable scenes, and step by step, from the same state, to 1e-12 in chaotic ones).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt

from . import _herd

#: The models :func:`rollout` steps.
MODELS: tuple[str, ...] = ("extended_sfm", "social_force")

#: PySocialForce's effective time step (s), the ``dt=None`` of ``"extended_sfm"``.
PYSOCIALFORCE_DT = 0.4
#: CrowdNav's time step (s), the ``dt=None`` of ``"social_force"``.
CROWDNAV_DT = 0.25


def rollout(
    model: str,
    state: npt.ArrayLike,
    steps: int,
    *,
    dt: float | None = None,
    groups: Iterable[Sequence[int]] | None = None,
    obstacles: npt.ArrayLike | None = None,
) -> npt.NDArray[np.float64]:
    """Steps a crowd ``steps`` times and returns ``[x, y, vx, vy]`` of every agent after each
    step, an ``(steps, n, 4)`` float64 array. Nothing is changed in place.

    Conventions are PySocialForce's (``pysocialforce.Simulator(state, groups, obstacles)``):

    - ``state``: ``(n, 7)`` rows ``[x, y, vx, vy, gx, gy, tau]`` (m, m/s, s), or ``(n, 6)``
      with tau = 0.5. Each agent's maximum speed is 1.3 × its speed in ``state``, so an agent
      given at rest never moves. The tau column is checked (positive) but, as in
      PySocialForce, unused: the desired force relaxes over 0.5 s for everyone.
    - ``groups``: lists of row indices (an agent may be in several groups); they add
      PySocialForce's group coherence, repulsion and gaze forces.
    - ``obstacles``: ``(m, 4)`` line segments ``(x1, x2, y1, y2)`` — note the order, both x
      first — each sampled at ``int(10 · length)`` points.
    - ``dt`` (s): for ``"extended_sfm"``, ``None`` is PySocialForce's effective step, 0.4 s.
      Its ``default.toml`` says ``step_width = 1.0`` under ``[scene]``, but the simulator
      looks the key up at the top level, misses, and uses its default 0.4; ``dt=None``
      reproduces that, so ``rollout("extended_sfm", s, k)`` equals
      ``Simulator(s, groups, obstacles).step(k)``. Any other ``dt`` must be in (0, 1) s
      (below twice the 0.5 s relaxation time, beyond which the explicit Euler step
      oscillates).
    - an agent within 0.5 m of its goal stops (velocity 0).

    ``model``:

    - ``"extended_sfm"``: PySocialForce 1.1.2's extended social force model (desired, social,
      obstacle and group forces with its default configuration; ``herd_sim::extended_sfm``).
    - ``"social_force"``: the CrowdNav family's social force (``herd_sim::social_force``:
      driving KI·(v_pref·ê − v), repulsion Σ A·exp((r_i + r_j − d)/B) away from every other
      agent, v' capped at v_pref; A = 2, B = 1, KI = 1), for agents of CrowdNav's human radius
      0.3 m and preferred speed 1 m/s. ``dt=None`` is CrowdNav's 0.25 s (any ``dt`` in (0, 2));
      the tau column is unused and it takes no ``groups`` or ``obstacles``.

    Raises ``ValueError`` naming the argument and the fix for an unknown model, NaN or
    infinite values, wrong shapes, bad group indices, or a ``dt`` the model cannot integrate. The
    computation runs with the GIL released.
    """
    if not isinstance(model, str):
        raise ValueError(f"model = {model!r}: must be a string, one of {MODELS}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValueError(f"steps = {steps!r}: must be a whole number ≥ 0 (how many steps to take)")
    s = _matrix("state", state, "(n, 7) rows [x, y, vx, vy, gx, gy, tau]")
    obs = None if obstacles is None else _matrix("obstacles", obstacles, "(m, 4) segments (x1, x2, y1, y2)")
    if obs is not None and obs.size == 0:
        obs = np.zeros((0, 4))
    if steps >= 2**62:
        raise ValueError(f"steps = {steps}: far too many to return; roll out fewer steps at a time")
    members = None if groups is None else _groups(groups, len(s))
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
            raise ValueError(f"dt = {dt!r}: must be a number of seconds, or None for the model's own step")
        dt = float(dt)
    return _herd.crowd_rollout(model, s, int(steps), dt, members, obs)


def _matrix(name: str, value: npt.ArrayLike, shape: str) -> npt.NDArray[np.float64]:
    try:
        a = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: must be a numeric array of {shape} ({e})") from None
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, 7 if name == "state" else 4)
    if a.ndim != 2:
        raise ValueError(f"{name} has shape {a.shape}: must be {shape}")
    return a


def _groups(groups: Iterable[Sequence[int]], n: int) -> list[list[int]]:
    out: list[list[int]] = []
    for k, g in enumerate(groups):
        if isinstance(g, (str, bytes)) or not isinstance(g, Iterable):
            raise ValueError(f"groups[{k}] = {g!r}: must be a list of agent indices (rows of state)")
        members: list[int] = []
        for j, m in enumerate(g):
            if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0:
                raise ValueError(f"groups[{k}][{j}] = {m!r}: must be an agent index ≥ 0 (a row of state)")
            if m >= 2**62:
                raise ValueError(f"groups[{k}][{j}] = {m}: must be an agent index below {n} (a row of state)")
            members.append(int(m))
        out.append(members)
    return out
