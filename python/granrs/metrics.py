"""Derived measurements from the result tables (polars + numpy).

All energies are in the units of the tables (scaled or SI, as the scene);
fractions are relative to ``e_in``, the sum of the chains' initial kinetic
energies. A quantity that cannot be measured (no table, no primary pulse,
too few samples) is ``None``, never NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import polars as pl

from . import _core

__all__ = [
    "ATTACHED_GAP_FACTOR",
    "BREATHER_LIFETIME_THRESHOLD",
    "CONTACT_ZERO_TOLERANCE",
    "MIN_FREQUENCY_CYCLES",
    "MIN_FREQUENCY_SAMPLES",
    "PRIMARY_PULSE_FRACTION",
    "energy_partition",
    "primary_pulse_end",
    "primary_pulse_gone",
    "attached",
    "localized_energy",
    "dominant_frequency",
    "breather_metrics",
    "flux_check",
    "summarize",
    "SUMMARY_KEYS",
]

# The summary rules' constants and key lists are the core's (which builds a
# batched sweep's summaries by the same rules): one home for both.
_RULES: dict[str, Any] = _core.METRICS

#: The primary pulse has gone when the breather energy first falls below
#: this fraction of its peak (after the peak).
PRIMARY_PULSE_FRACTION: float = _RULES["PRIMARY_PULSE_FRACTION"]

#: The breather "lives" while its energy is at least this fraction of its
#: post-primary peak.
BREATHER_LIFETIME_THRESHOLD: float = _RULES["BREATHER_LIFETIME_THRESHOLD"]

#: The chain end counts as at the interface while the gap between the last
#: granule and the boundary is at most this multiple of the largest
#: interface overlap of the run (the compression scale of the impact).
ATTACHED_GAP_FACTOR: float = _RULES["ATTACHED_GAP_FACTOR"]

#: The interface force counts as zero (contact open) at or below this
#: fraction of its maximum over the run.
CONTACT_ZERO_TOLERANCE = 1e-9

#: Fewer samples after the primary pulse than this give no frequency.
MIN_FREQUENCY_SAMPLES: int = _RULES["MIN_FREQUENCY_SAMPLES"]

#: A dominant frequency needs at least this many cycles in the signal.
MIN_FREQUENCY_CYCLES: float = _RULES["MIN_FREQUENCY_CYCLES"]

#: Keys every summary has (docs/model.md), with None where unmeasurable.
SUMMARY_KEYS: tuple[str, ...] = tuple(_RULES["SUMMARY_KEYS"])

_BREATHER_KEYS: tuple[str, ...] = tuple(_RULES["BREATHER_KEYS"])


def _finite_or_none(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _fraction(numerator: Any, e_in: Any) -> float | None:
    num, den = _finite_or_none(numerator), _finite_or_none(e_in)
    if num is None or den is None or den <= 0.0:
        return None
    return num / den


def energy_partition(energy: pl.DataFrame, e_in: float) -> dict[str, float | None]:
    """Where the input energy is at the last recorded row (the last step).

    - ``transmitted_fraction`` = boundary(t_end) / e_in
    - ``reflected_fraction`` = (chain_kinetic + chain_potential)(t_end) / e_in
      (energy left in the chains, without the interface potential)
    - ``interface_fraction`` = interface_potential(t_end) / e_in

    With 2+ chains, the per-chain columns (``chain_kinetic_0``, ...) also give
    ``reflected_fraction_<j>`` and ``interface_fraction_<j>``.
    All are None if ``e_in <= 0`` or the table is empty.
    """
    out: dict[str, float | None] = {
        "transmitted_fraction": None,
        "reflected_fraction": None,
        "interface_fraction": None,
    }
    if energy.height == 0:
        return out
    last = energy.sort("t").row(-1, named=True)
    out["transmitted_fraction"] = _fraction(last["boundary"], e_in)
    out["reflected_fraction"] = _fraction(last["chain_kinetic"] + last["chain_potential"], e_in)
    out["interface_fraction"] = _fraction(last["interface_potential"], e_in)
    j = 0
    while f"chain_kinetic_{j}" in last and f"chain_potential_{j}" in last:
        out[f"reflected_fraction_{j}"] = _fraction(last[f"chain_kinetic_{j}"] + last[f"chain_potential_{j}"], e_in)
        if f"interface_potential_{j}" in last:
            out[f"interface_fraction_{j}"] = _fraction(last[f"interface_potential_{j}"], e_in)
        j += 1
    return out


def primary_pulse_end(t: np.ndarray, force: np.ndarray) -> float | None:
    """The time at which the interface force first returns to zero after its
    first positive peak, i.e. when the contact first opens after the primary
    pulse arrived.

    "Zero" means ``force <= CONTACT_ZERO_TOLERANCE * max(force)``. None if the
    force is never positive (e.g. a free chain end) or never returns to zero.
    """
    t = np.asarray(t, dtype=float)
    force = np.asarray(force, dtype=float)
    if force.size == 0:
        return None
    fmax = float(np.nanmax(force))
    if not fmax > 0.0:
        return None
    zero = CONTACT_ZERO_TOLERANCE * fmax
    positive = np.flatnonzero(force > zero)
    start = int(positive[0])
    closed = np.flatnonzero(force[start:] <= zero)
    if closed.size == 0:
        return None
    return float(t[start + int(closed[0])])


def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float]:
    """``x`` on a uniform grid: as recorded if the steps agree to 1e-6; the
    last sample dropped if only the last interval differs (the core always
    records the last step, which may end a shorter interval); otherwise
    linearly interpolated onto the median step."""
    steps = np.diff(t)
    h = float(np.median(steps))
    regular = np.abs(steps - h) <= 1e-6 * abs(h)
    if np.all(regular):
        return x, h
    if np.all(regular[:-1]):
        return x[:-1], h
    grid = t[0] + h * np.arange(int(math.floor((t[-1] - t[0]) / h)) + 1)
    return np.interp(grid, t, x), h


def dominant_frequency(t: np.ndarray, x: np.ndarray) -> float | None:
    """Dominant frequency (cycles per time unit) of ``x(t)``.

    The signal is put on the uniform recorded grid (see ``_uniform``), its
    least-squares straight line removed,
    a Hann window applied and the peak of ``|rfft|`` above the zero bin taken,
    refined by a parabola through the log-magnitudes of the peak bin and its
    neighbours (a shift of at most half a bin). None with fewer than
    ``MIN_FREQUENCY_SAMPLES`` samples, a constant signal, or a peak of fewer
    than ``MIN_FREQUENCY_CYCLES`` cycles over the signal's span.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    keep = np.isfinite(t) & np.isfinite(x)
    t, x = t[keep], x[keep]
    if t.size < MIN_FREQUENCY_SAMPLES:
        return None
    x, h = _uniform(t, x)
    if x.size < MIN_FREQUENCY_SAMPLES or not h > 0.0:
        return None
    # remove the straight-line trend (e.g. a granule drifting with the
    # boundary), not only the mean, so that the peak is an oscillation. The
    # least-squares line in closed form, as the core computes it: np.polyfit
    # goes through LAPACK, after which OpenBLAS's threads spin for a while
    # and took one of two cores from the runs that followed (10% of a
    # process's samples in `perf`).
    n = np.arange(x.size, dtype=float) - 0.5 * (x.size - 1)
    x = x - x.mean()
    x = (x - (np.sum(n * x) / np.sum(n * n)) * n) * np.hanning(x.size)
    spectrum = np.abs(np.fft.rfft(x))
    if spectrum.size < 3 or not spectrum[1:].max() > 0.0:
        return None
    k = 1 + int(np.argmax(spectrum[1:]))
    shift = 0.0
    if 1 <= k - 1 and k + 1 < spectrum.size and min(spectrum[k - 1], spectrum[k + 1]) > 0.0:
        a, b, c = np.log(spectrum[k - 1 : k + 2])
        denom = a - 2.0 * b + c
        if denom < 0.0:
            shift = float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5))
    if k + shift < MIN_FREQUENCY_CYCLES:
        # fewer than two cycles in the signal: a trend, not an oscillation
        return None
    return (k + shift) / (x.size * h)


def primary_pulse_gone(t: np.ndarray, energy: np.ndarray, fraction: float = PRIMARY_PULSE_FRACTION) -> float | None:
    """The time at which the primary pulse has left the interface region:
    the first sample after the peak of ``energy`` (the breather energy) at
    which it is below ``fraction`` x the peak.

    None if the energy is never positive or never falls that far (the
    pulse is still there at t_end).
    """
    t = np.asarray(t, dtype=float)
    energy = np.asarray(energy, dtype=float)
    if energy.size == 0 or not np.nanmax(energy) > 0.0:
        return None
    k = int(np.nanargmax(energy))
    below = np.flatnonzero(energy[k:] < fraction * energy[k])
    if below.size == 0:
        return None
    return float(t[k + int(below[0])])


def attached(overlap: np.ndarray, factor: float = ATTACHED_GAP_FACTOR) -> np.ndarray:
    """Whether the chain end is at the interface, per row: the gap between
    the last granule and the boundary, ``-overlap``, is at most ``factor``
    x the largest overlap of the run. All True if the overlap never
    exceeds zero (no impact: nothing to compare with)."""
    overlap = np.asarray(overlap, dtype=float)
    dmax = float(np.nanmax(overlap)) if overlap.size else 0.0
    if not dmax > 0.0:
        return np.ones(overlap.shape, dtype=bool)
    return -overlap <= factor * dmax


def localized_energy(rows: pl.DataFrame) -> np.ndarray:
    """The breather energy counted only while the chain end is at the
    interface (:func:`attached`), else 0: granules that rebounded and fly
    away at constant speed carry kinetic energy in the last n_b granules
    for ever, but it is not localised at the interface. Without an
    ``overlap`` column, the breather energy as it is."""
    energy = rows["breather_energy"].to_numpy().astype(float)
    if "overlap" not in rows.columns:
        return energy
    return np.where(attached(rows["overlap"].to_numpy()), energy, 0.0)


def breather_metrics(
    interface: pl.DataFrame,
    e_in: float,
    t_primary: float | None = None,
    chain: int = 0,
) -> dict[str, float | bool | None]:
    """Transient-breather metrics of one chain (default chain 0, the
    excited chain) from the interface table (docs/metrics.md).

    ``breather_energy`` E_b(t) (computed by the core) is the kinetic energy
    of the chain's last n_b granules, plus the potential of the contacts
    among them, plus the interface potential; n_b is the scene's
    ``output.breather_granules`` (default 4). The localised energy E_loc(t)
    is E_b(t) while the chain end is at the interface, else 0 (see
    :func:`localized_energy`).

    - ``breather_peak_fraction`` = max over all rows of E_b / e_in (the
      primary pulse arriving in the last n_b granules).
    - ``breather_t_primary``: the primary pulse has gone (see
      :func:`primary_pulse_gone`), or the ``t_primary`` given.
    - ``breather_peak_after_fraction`` = max of E_loc / e_in for t > t_primary.
    - ``breather_lifetime``: the last time after t_primary at which E_loc >=
      0.1 x its post-primary peak, minus t_primary; 0 if there is none.
      ``breather_censored`` is True when that last time is t_end (the
      breather outlived the run, so the lifetime is a lower bound).
    - ``breather_mean_fraction`` = time mean of E_loc / e_in over the rows
      with t > t_primary (trapezoidal rule divided by the span; the one
      value if there is one row).
    - ``breather_mean_alive_fraction``: the same mean over the lifetime only.
    - ``breather_frequency``: dominant frequency (cycles per time unit) of
      ``last_velocity`` over the lifetime, see :func:`dominant_frequency`
      (None with fewer than ``MIN_FREQUENCY_SAMPLES`` samples).

    Everything but the peak is None when t_primary is unknown; fractions are
    None when ``e_in <= 0``.
    """
    out: dict[str, float | bool | None] = dict.fromkeys(_BREATHER_KEYS)
    rows = interface
    if "chain" in rows.columns:
        rows = rows.filter(pl.col("chain") == chain)
    rows = rows.sort("t")
    if rows.height == 0:
        return out
    t = rows["t"].to_numpy().astype(float)
    energy = rows["breather_energy"].to_numpy().astype(float)
    out["breather_peak_fraction"] = _fraction(np.nanmax(energy), e_in)
    if t_primary is None:
        t_primary = primary_pulse_gone(t, energy)
    if t_primary is None:
        return out
    out["breather_t_primary"] = float(t_primary)
    local = localized_energy(rows)
    after = t > t_primary
    t_after, e_after = t[after], local[after]
    if t_after.size == 0:
        out["breather_lifetime"] = 0.0
        out["breather_censored"] = False
        return out
    out["breather_mean_fraction"] = _fraction(_time_mean(t_after, e_after), e_in)
    peak_after = float(np.nanmax(e_after))
    out["breather_peak_after_fraction"] = _fraction(peak_after, e_in)
    if not peak_after > 0.0:
        out["breather_lifetime"] = 0.0
        out["breather_censored"] = False
        return out
    alive = np.flatnonzero(e_after >= BREATHER_LIFETIME_THRESHOLD * peak_after)
    last = int(alive[-1])
    out["breather_lifetime"] = float(t_after[last] - t_primary)
    out["breather_censored"] = bool(last == t_after.size - 1)
    window = slice(0, last + 1)
    out["breather_mean_alive_fraction"] = _fraction(_time_mean(t_after[window], e_after[window]), e_in)
    if "last_velocity" in rows.columns:
        velocity = rows["last_velocity"].to_numpy()[after][window]
        out["breather_frequency"] = _finite_or_none(dominant_frequency(t_after[window], velocity))
    return out


def _time_mean(t: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal time mean of ``x(t)``; the one value for one sample."""
    if t.size == 1 or not t[-1] > t[0]:
        return float(x[0])
    return float(np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(t)) / (t[-1] - t[0]))


def flux_check(interface: pl.DataFrame, energy: pl.DataFrame | None, e_in: float | None) -> dict[str, float | None]:
    """The interface flux check from the recorded tables: the work done on
    the boundary, W = sum over chains of the time integral of the interface
    power P = F_b dw_c/dt (trapezoidal rule over the recorded rows), against
    the boundary energy gained, E_bnd(t_end) - E_bnd(0).

    Returns ``flux_work_recorded`` = W and ``flux_error_recorded`` =
    |W - (E_bnd(t_end) - E_bnd(0))| / e_in (None without the tables or with
    ``e_in <= 0``). The core's ``flux_error`` is the same check with the
    integral taken on every step; this one, on every ``output.every``-th
    step, also checks what the tables hold.
    """
    out: dict[str, float | None] = {"flux_work_recorded": None, "flux_error_recorded": None}
    if interface.height == 0 or "power" not in interface.columns:
        return out
    per_step = (
        interface.sort("t")
        .group_by("chain", maintain_order=True)
        .agg((0.5 * (pl.col("power") + pl.col("power").shift(1)) * pl.col("t").diff()).sum().alias("work"))
        if "chain" in interface.columns
        else interface.sort("t").select(
            (0.5 * (pl.col("power") + pl.col("power").shift(1)) * pl.col("t").diff()).sum().alias("work")
        )
    )
    work = float(per_step["work"].sum())
    out["flux_work_recorded"] = work
    if energy is not None and energy.height > 0:
        boundary = energy.sort("t")["boundary"]
        out["flux_error_recorded"] = _fraction(abs(work - (float(boundary[-1]) - float(boundary[0]))), e_in)
    return out


def summarize(stats: Mapping[str, Any], tables: Mapping[str, pl.DataFrame | None]) -> dict[str, Any]:
    """The summary of one run: the core's ``stats`` (with the energy
    partition above the static state; the energy table or the stats' end
    energies fill any fraction the stats lack), then the breather metrics
    of chain 0 and the flux check of the recorded tables (None without an
    interface table). Every key of ``SUMMARY_KEYS`` is present.
    """
    summary: dict[str, Any] = dict(stats)
    e_in = _finite_or_none(summary.get("e_in"))
    energy = tables.get("energy")
    # The core's fractions are of the energies above the static state (of a
    # precompressed scene), the energy table's columns hold the energies
    # themselves: the table only fills fractions the core did not give.
    if energy is not None and energy.height > 0:
        for key, value in energy_partition(energy, e_in if e_in is not None else 0.0).items():
            if summary.get(key) is None:
                summary[key] = value
    for key, end in (
        ("transmitted_fraction", "e_boundary_end"),
        ("reflected_fraction", "e_chains_end"),
        ("interface_fraction", "e_interface_end"),
    ):
        if summary.get(key) is None:
            summary[key] = _fraction(summary.get(end), e_in)
    interface = tables.get("interface")
    if interface is not None and e_in is not None:
        summary.update(breather_metrics(interface, e_in))
    if interface is not None:
        summary.update(flux_check(interface, energy, e_in))
    for key in SUMMARY_KEYS + _BREATHER_KEYS:
        summary.setdefault(key, None)
    return summary
