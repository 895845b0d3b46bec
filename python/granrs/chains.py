"""Several chains on one boundary: energy exchange and wave arrival.

A chain that nothing sets in motion (no impact velocity, initial
velocities, striker, pulse or force table) is *unexcited*: it only receives energy
through the boundary. With no precompression and a contact force
``F = k max(d, 0)^(3/2) >= 0``, its last granule is pushed only while the
boundary moves *towards* it (``w_contact < 0``; w is positive in the
direction in which the chains push). On a membrane without foundation the
response to a compressive pulse is ``w >= 0`` everywhere until edge
reflections arrive, so a receiver is not pushed at all by the direct wave;
with a foundation the response oscillates (frequency ``sqrt(k_f/rho)``
behind the front) and a receiver is pushed once w swings negative.

Hence two separate measurements:

- :func:`energy_received` - how much energy each unexcited chain takes up;
- :func:`arrival_times` - when the boundary wave reaches each contact point,
  measured on the boundary displacement ``w_contact`` (which does not need
  the receiver to be pushed), compared with distance / wave speed.

Both take a :class:`granrs.Result` whose scene has 2+ chains and return
polars DataFrames, one row per chain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import polars as pl

from .spectra import wave_speed

if TYPE_CHECKING:
    from .result import Result

__all__ = [
    "ARRIVAL_THRESHOLD",
    "ONSET_TOLERANCE",
    "contact_points",
    "excited_chains",
    "chain_energy",
    "energy_received",
    "contact_onset",
    "threshold_crossing",
    "first_reflection_distance",
    "arrival_times",
]

#: Default arrival threshold: the wave has arrived at a contact point when
#: |w_contact| has risen to this fraction of its maximum (see
#: :func:`threshold_crossing`).
ARRIVAL_THRESHOLD = 0.1

#: The contact of a chain is closed ("onset") once its interface force
#: exceeds this fraction of its maximum over the run (the force is exactly 0
#: while the contact is open).
ONSET_TOLERANCE = 1e-9


# -- the scene's chains ---------------------------------------------------------


def _scene_dict(result: Result) -> dict[str, Any]:
    scene = getattr(result, "scene", None)
    if scene is None:
        raise ValueError("the result carries no scene (needed for the chains' contact points)")
    return scene.to_dict()


def contact_points(result: Result) -> np.ndarray:
    """The chains' contact points ``at`` as an array of shape (chains, 2)
    (default: the boundary's centre; a string's points have y = 0)."""
    data = _scene_dict(result)
    size = data.get("boundary", {}).get("size") or [0.0, 0.0]
    centre = [0.5 * float(size[0]), 0.5 * float(size[-1]) if len(size) > 1 else 0.0]
    pts = []
    for chain in data.get("chains", []):
        at = chain.get("at")
        if at is None:
            at = centre
        at = [float(v) for v in at]
        pts.append([at[0], at[1] if len(at) > 1 else 0.0])
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def excited_chains(result: Result) -> list[int]:
    """Indices of the chains that something sets in motion: an impact
    velocity, a list of initial velocities, a striker, a force pulse or a
    force table (the core's own rule; the others are receivers)."""
    data = _scene_dict(result)
    return [j for j, c in enumerate(data.get("chains", [])) if _is_excited(c)]


def _is_excited(chain: dict) -> bool:
    def nonzero(x: Any) -> bool:
        return float(x or 0.0) != 0.0

    striker = chain.get("striker") or {}
    pulse = chain.get("pulse") or {}
    return (
        nonzero(chain.get("velocity", 0.0))
        or any(nonzero(v) for v in chain.get("velocities") or [])
        or nonzero(striker.get("velocity", 0.0))
        or nonzero(pulse.get("amplitude", 0.0))
        or any(len(row) > 1 and nonzero(row[1]) for row in chain.get("force_table") or [])
    )


# -- energy received -----------------------------------------------------------


def chain_energy(result: Result, chain: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, E_j(t))``: chain ``chain``'s energy, kinetic + inter-granule
    potential + the potential of its boundary contact, from the energy
    table's per-chain columns (the totals for a one-chain scene)."""
    energy = result.energy
    if energy is None or energy.height == 0:
        raise ValueError("the result has no energy table (output.energy = true)")
    energy = energy.sort("t")
    names = [f"chain_kinetic_{chain}", f"chain_potential_{chain}", f"interface_potential_{chain}"]
    if all(n in energy.columns for n in names):
        e = sum(energy[n].to_numpy() for n in names)
    elif chain == 0 and "chain_kinetic_1" not in energy.columns:
        e = energy["chain_kinetic"].to_numpy() + energy["chain_potential"].to_numpy()
        e = e + energy["interface_potential"].to_numpy()
    else:
        raise ValueError(f"the energy table has no columns for chain {chain}")
    return energy["t"].to_numpy(), np.asarray(e, dtype=float)


def energy_received(result: Result, source: int | None = None) -> pl.DataFrame:
    """Energy taken up by each unexcited chain, as fractions of ``e_in``
    (the total initial kinetic energy of the scene).

    One row per unexcited chain ``j`` with
    ``E_j(t) = chain_kinetic_j + chain_potential_j + interface_potential_j``:

    - ``distance``: |at_j - at_source| (source: the given chain, else the
      nearest excited chain);
    - ``max_fraction`` = max_t E_j / e_in and ``t_max`` its time;
    - ``final_fraction`` = E_j(t_end) / e_in (the interface potential is part
      of it: a chain still pressing on the boundary at t_end holds energy
      there);
    - ``final_chain_fraction``: the same without the interface potential
      (energy that left the boundary for good if the contact is open).
    """
    e_in = float(result.summary.get("e_in") or 0.0)
    if not e_in > 0.0:
        raise ValueError("e_in is not positive: no excited chain")
    pts = contact_points(result)
    excited = excited_chains(result)
    energy = result.energy
    rows = []
    for j in range(pts.shape[0]):
        if j in excited:
            continue
        src = source if source is not None else min(excited, key=lambda i: float(np.hypot(*(pts[i] - pts[j]))))
        t, e = chain_energy(result, j)
        k = int(np.argmax(e))
        last_ip = float(energy.sort("t")[f"interface_potential_{j}"][-1])  # type: ignore[union-attr]
        rows.append(
            {
                "chain": j,
                "source": int(src),
                "distance": float(np.hypot(*(pts[j] - pts[src]))),
                "max_fraction": float(e[k] / e_in),
                "t_max": float(t[k]),
                "final_fraction": float(e[-1] / e_in),
                "final_chain_fraction": float((e[-1] - last_ip) / e_in),
            }
        )
    schema = {
        "chain": pl.Int64,
        "source": pl.Int64,
        "distance": pl.Float64,
        "max_fraction": pl.Float64,
        "t_max": pl.Float64,
        "final_fraction": pl.Float64,
        "final_chain_fraction": pl.Float64,
    }
    return pl.DataFrame(rows, schema=schema)


# -- arrival times -------------------------------------------------------------


def _interface_of(result: Result, chain: int) -> pl.DataFrame:
    interface = result.interface
    if interface is None or interface.height == 0:
        raise ValueError("the result has no interface table (output.interface = true)")
    rows = interface.filter(pl.col("chain") == chain).sort("t")
    if rows.height == 0:
        raise ValueError(f"the interface table has no rows for chain {chain}")
    return rows


def contact_onset(result: Result, chain: int) -> float | None:
    """The first recorded time at which chain ``chain``'s boundary contact
    carries force (force > ``ONSET_TOLERANCE`` x its maximum); None if it
    never does. Resolution: the recording interval ``output.every * dt``."""
    rows = _interface_of(result, chain)
    force = rows["force"].to_numpy()
    fmax = float(np.max(force)) if force.size else 0.0
    if not fmax > 0.0:
        return None
    return float(rows["t"].to_numpy()[int(np.argmax(force > ONSET_TOLERANCE * fmax))])


def threshold_crossing(
    t: np.ndarray, w: np.ndarray, threshold: float = ARRIVAL_THRESHOLD, t_max: float | None = None
) -> float | None:
    """The time at which ``|w|`` rose to ``threshold`` x its maximum on the
    rise that leads to that maximum.

    The maximum is taken over ``t <= t_max`` (all samples if None). From the
    sample of the maximum we walk back while ``|w| >= threshold * max``; the
    arrival is the upward crossing at the start of that run, linearly
    interpolated between samples. Walking back from the peak, rather than
    taking the first sample above the threshold, ignores the small
    instantaneous far-field response of a truncated mode set (the projection
    of a point-like impulse on finitely many modes is non-zero everywhere at
    t = 0+, at the percent level of the direct wave's peak).
    None if w is zero throughout.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(w, dtype=float))
    if t_max is not None:
        keep = t <= t_max
        t, a = t[keep], a[keep]
    if a.size == 0 or not float(a.max()) > 0.0:
        return None
    ip = int(np.argmax(a))
    level = threshold * a[ip]
    j = ip
    while j > 0 and a[j - 1] >= level:
        j -= 1
    if j == 0:
        return float(t[0])
    return float(t[j - 1] + (level - a[j - 1]) / (a[j] - a[j - 1]) * (t[j] - t[j - 1]))


def first_reflection_distance(result: Result, source: Sequence[float], receiver: Sequence[float]) -> float:
    """Length of the shortest path from ``source`` to ``receiver`` that
    reflects once off an edge (first-order image sources across each edge of
    the rectangle ``[0, Lx] x [0, Ly]``, or both ends of a string); inf
    for boundaries without edges."""
    b = _scene_dict(result).get("boundary", {})
    size = [float(v) for v in (b.get("size") or [])]
    sx, sy = float(source[0]), float(source[1])
    rx, ry = float(receiver[0]), float(receiver[1])
    if b.get("kind") in ("membrane", "plate") and len(size) == 2:
        lx, ly = size
        images = [(-sx, sy), (2 * lx - sx, sy), (sx, -sy), (sx, 2 * ly - sy)]
    elif b.get("kind") == "string" and len(size) >= 1:
        images = [(-sx, sy), (2 * size[0] - sx, sy)]
    else:
        return math.inf
    return min(math.hypot(ix - rx, iy - ry) for ix, iy in images)


def arrival_times(
    result: Result,
    threshold: float = ARRIVAL_THRESHOLD,
    source: int | None = None,
    direct_only: bool = True,
) -> pl.DataFrame:
    """When the boundary wave from the source chain reaches each chain's
    contact point, against distance / wave speed.

    The source is the given chain, else the excited chain whose contact
    closes first. Columns, one row per chain (the source included, at
    distance 0):

    - ``distance`` d = |at_j - at_source|; ``d_over_c`` = d / c with
      ``c = sqrt(T/rho)`` (None on a plate, which has no front speed);
    - ``t_onset``: the source's contact onset (:func:`contact_onset`);
    - ``t_arrival``: :func:`threshold_crossing` of chain j's ``w_contact``
      at ``threshold`` (default 0.1) of its maximum; with ``direct_only``
      the maximum is sought only before the earliest edge reflection could
      arrive, ``t_onset + first_reflection_distance / c``, so that the
      direct wave is timed, not a larger reflected one;
    - ``delay = t_arrival - t_onset``, ``ratio = delay / d_over_c``;
    - ``delay_w = t_arrival - t_arrival(source)``: the delay measured from
      the source's own w_contact crossing the same threshold (the rise time
      of the source's load then largely cancels);
    - ``w_max`` and ``w_min``: extremes of w_contact over the run (w < 0
      means the boundary moved towards that chain).

    With a disk load of radius a the first signal can reach the receiver's
    disk at (d - 2a)/c, and a truncated mode set smooths the front over
    about L / m_max; both make a threshold arrival slightly early.
    """
    pts = contact_points(result)
    n = pts.shape[0]
    if source is None:
        found = {j: contact_onset(result, j) for j in excited_chains(result)}
        onsets = {j: v for j, v in found.items() if v is not None}
        if not onsets:
            raise ValueError("no excited chain ever touches the boundary")
        source = min(onsets, key=lambda j: onsets[j])
    t_onset = contact_onset(result, source)
    if t_onset is None:
        raise ValueError(f"chain {source} never touches the boundary")
    try:
        c: float | None = wave_speed(result)
    except ValueError:
        c = None
    rows = []
    series: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for j in range(n):
        rows_j = _interface_of(result, j)
        series[j] = (rows_j["t"].to_numpy(), rows_j["w_contact"].to_numpy())
    for j in range(n):
        t, w = series[j]
        d = float(np.hypot(*(pts[j] - pts[source])))
        t_max = None
        if direct_only and c is not None:
            reach = first_reflection_distance(result, pts[source], pts[j])
            if math.isfinite(reach):
                t_max = t_onset + reach / c
        rows.append(
            {
                "chain": j,
                "source": int(source),
                "distance": d,
                "d_over_c": d / c if c is not None else None,
                "t_onset": t_onset,
                "t_arrival": threshold_crossing(t, w, threshold, t_max),
                "t_window_end": t_max,
                "w_max": float(np.max(w)),
                "w_min": float(np.min(w)),
            }
        )
    rows_src = next(r for r in rows if r["chain"] == source)
    t_src = rows_src["t_arrival"]
    for r in rows:
        ta = r["t_arrival"]
        r["delay"] = ta - t_onset if ta is not None else None
        r["delay_w"] = ta - t_src if ta is not None and t_src is not None else None
        doc = r["d_over_c"]
        r["ratio"] = r["delay"] / doc if r["delay"] is not None and doc else None
    order = [
        "chain",
        "source",
        "distance",
        "d_over_c",
        "t_onset",
        "t_arrival",
        "delay",
        "delay_w",
        "ratio",
        "t_window_end",
        "w_max",
        "w_min",
    ]
    schema = {k: (pl.Int64 if k in ("chain", "source") else pl.Float64) for k in order}
    return pl.DataFrame([{k: r[k] for k in order} for r in rows], schema=schema)
