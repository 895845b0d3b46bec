"""Figures of one result, drawn with matplotlib's Agg renderer into PNGs.

Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas rather
than through pyplot, so importing this module never changes the backend of
an interactive session and works without a display.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .result import Result

__all__ = ["JOURNAL_RC", "energy_partition", "journal_style", "spacetime", "write_figures"]

#: Font sizes (points at the saved size) for every figure granrs and its
#: studies write: nothing below 9 pt, so a figure printed at its own size
#: reads like the text beside it.
JOURNAL_RC: dict[str, Any] = {
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "legend.fontsize": 9,
    "legend.title_fontsize": 9,
    "figure.titlesize": 11,
}


@contextlib.contextmanager
def journal_style() -> Iterator[None]:
    """Draw figures created inside this block with :data:`JOURNAL_RC`
    (fonts are fixed when an artist is created, so the whole figure is
    built inside it)."""
    with mpl.rc_context(JOURNAL_RC):
        yield


_ENERGY_CURVES = (
    ("chain_kinetic", "chain kinetic"),
    ("chain_potential", "chain potential"),
    ("interface_potential", "interface potential"),
    ("boundary", "boundary"),
    ("total", "total"),
)


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(target, dpi=120)
    return target


def _title(result: Result, what: str) -> str:
    name = result.scene.name if result.scene is not None else None
    return f"{name}: {what}" if name else what


def _time_label(result: Result) -> str:
    units = result.stats.get("units")
    return "t (s)" if units == "si" else "t (scaled)" if units == "scaled" else "t"


def energy_partition(result: Result, path: str | os.PathLike[str]) -> Path | None:
    """Chain kinetic, chain potential, interface potential, boundary and
    total energy versus t, each divided by e_in. None (nothing written)
    without an energy table."""
    energy = result.energy
    if energy is None or energy.height == 0:
        return None
    e_in = result.summary.get("e_in")
    normalised = isinstance(e_in, (int, float)) and e_in > 0
    scale = float(e_in) if normalised and e_in is not None else 1.0
    t = energy["t"].to_numpy()
    with journal_style():
        return _energy_figure(result, energy, t, scale, normalised, path)


def _energy_figure(result: Result, energy: Any, t: Any, scale: float, normalised: bool, path: Any) -> Path:
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for column, label in _ENERGY_CURVES:
        if column in energy.columns:
            style: dict[str, Any] = {"color": "black", "linewidth": 1.0, "linestyle": "--"} if column == "total" else {}
            ax.plot(t, energy[column].to_numpy() / scale, label=label, **style)
    ax.set_xlabel(_time_label(result))
    units = result.stats.get("units")
    raw = "E (J)" if units == "si" else "E (scaled)" if units == "scaled" else "E"
    ax.set_ylabel("E / E_in" if normalised else raw)
    ax.set_title(_title(result, "energy partition"))
    ax.grid(alpha=0.3)
    # Outside the axes: inside, it would hide the total line at 1.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


def spacetime(result: Result, path: str | os.PathLike[str], chain: int = 0) -> Path | None:
    """Space-time map of one chain (default chain 0): granule index versus
    t, colour = velocity / V0 (the chain's impact velocity; max |v| if it is
    unexcited). None (nothing written) without a granules table."""
    granules = result.granules
    if granules is None:
        return None
    rows = granules.filter(granules["chain"] == chain)
    if rows.height == 0:
        return None
    t = rows["t"].to_numpy()
    g = rows["granule"].to_numpy().astype(np.int64)
    v = rows["v"].to_numpy()
    times = np.unique(t)
    grid = np.full((int(g.max()) + 1, times.size), np.nan)
    grid[g, np.searchsorted(times, t)] = v

    v0 = result.scene.get(f"chains.{chain}.velocity", None) if result.scene is not None else None
    if isinstance(v0, (int, float)) and v0 != 0:
        scale, label = abs(float(v0)), "v / V0"
    else:
        peak = float(np.nanmax(np.abs(v))) if v.size else 0.0
        scale, label = (peak if peak > 0 else 1.0), "v / max|v|"
    values = grid / scale
    limit = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 1.0
    limit = limit if limit > 0 else 1.0

    with journal_style():
        return _spacetime_figure(result, times, grid, values, limit, label, chain, path)


def _spacetime_figure(
    result: Result, times: Any, grid: Any, values: Any, limit: float, label: str, chain: int, path: Any
) -> Path:
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    half = 0.5 * (times[1] - times[0]) if times.size > 1 else 0.5
    image = ax.imshow(
        values,
        origin="lower",
        aspect="auto",
        interpolation="nearest",
        cmap="RdBu_r",
        vmin=-limit,
        vmax=limit,
        extent=(float(times[0]) - half, float(times[-1]) + half, -0.5, grid.shape[0] - 0.5),
    )
    fig.colorbar(image, ax=ax, label=f"{label} (dimensionless)")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(_time_label(result))
    ax.set_ylabel("granule (0 = struck, last touches the boundary)")
    ax.set_title(_title(result, f"chain {chain} velocity"))
    return _save(fig, path)


def write_figures(result: Result, directory: str | os.PathLike[str]) -> list[Path]:
    """Write ``energy.png`` and ``spacetime.png`` into ``directory`` (each
    only if its table was recorded); returns the files written."""
    out = Path(directory)
    written = []
    for name, draw in (("energy.png", energy_partition), ("spacetime.png", spacetime)):
        path = draw(result, out / name)
        if path is None:
            # Do not leave a figure of an earlier run beside this run's tables.
            (out / name).unlink(missing_ok=True)
        else:
            written.append(path)
    return written
