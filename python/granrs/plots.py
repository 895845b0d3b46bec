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

__all__ = [
    "JOURNAL_RC",
    "energy_partition",
    "field_movie",
    "field_snapshots",
    "journal_style",
    "spacetime",
    "write_figures",
]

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


# -- the boundary field ---------------------------------------------------------


class _Field:
    """A result's field snapshots as arrays, cut to the window shown:
    ``w[i, j, k]`` at time ``t[i]``, position ``(x[j], y[k])`` (a string:
    one y); ``contacts`` the chains' contact points."""

    def __init__(self, result: Result, window: float | None) -> None:
        from .spectra import field_array

        t, x, y, w = field_array(result)
        contacts = _contact_points(result)
        if window is not None:
            if window <= 0:
                raise ValueError(f"window = {window}: the half-width shown must be > 0")
            cx, cy = contacts[0] if contacts else (0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1]))
            keep_x = np.abs(x - cx) <= window
            keep_y = np.abs(y - cy) <= window if y.size > 1 else np.ones(1, dtype=bool)
            if keep_x.sum() < 2 or (y.size > 1 and keep_y.sum() < 2):
                raise ValueError(f"window = {window}: fewer than 2 grid points of the field that close to the contact")
            x, y, w = x[keep_x], y[keep_y], w[:, keep_x][:, :, keep_y]
        self.t, self.x, self.y, self.w = t, x, y, w
        self.contacts = contacts
        self.string = y.size == 1

    def scale(self, chosen: list[int], limit: float | None) -> tuple[float, str]:
        """The colour (or w-axis) limit of the snapshots ``chosen``: the
        largest |w| among them, or ``limit``; and matplotlib's colour-bar
        ``extend`` ("both" when ``limit`` cuts some values off)."""
        peak = float(np.max(np.abs(self.w[chosen]))) if self.w.size else 0.0
        if limit is None:
            return (peak if peak > 0 else 1.0), "neither"
        if not limit > 0:
            raise ValueError(f"limit = {limit}: the colour scale's limit must be > 0")
        return float(limit), "both" if peak > limit else "neither"

    def pick(self, times: Any | None, count: int) -> list[int]:
        """Indices of the snapshots nearest to ``times`` (each once, in
        order), or ``count`` spread evenly over the record (t = 0 left out
        when there are more: nothing has moved yet)."""
        if times is None:
            start = 1 if self.t.size > count else 0
            picked = np.linspace(start, self.t.size - 1, min(count, self.t.size))
            return sorted({int(round(i)) for i in picked})
        wanted = np.atleast_1d(np.asarray(times, dtype=float))
        if wanted.size == 0:
            raise ValueError("times: give at least one time")
        return sorted({int(np.argmin(np.abs(self.t - tw))) for tw in wanted})


def _contact_points(result: Result) -> list[tuple[float, float]]:
    """Each chain's contact point (x, y) on the boundary (y = 0 on a
    string), from the scene: ``at``, or the centre where it is left out."""
    scene = result.scene
    if scene is None:
        return []
    size = scene.get("boundary.size", None)
    points = []
    for chain in scene.get("chains", []):
        at = chain.get("at")
        if at is None and size is not None:
            at = [0.5 * float(s) for s in size]
        if at is not None:
            points.append((float(at[0]), float(at[1]) if len(at) > 1 else 0.0))
    return points


def _map(ax: Any, field: _Field, i: int, limit: float) -> Any:
    """Snapshot ``i`` of a membrane or plate on ``ax`` (x along the
    horizontal), on the scale -limit..limit, the contacts marked; returns
    the image."""
    image = ax.imshow(
        field.w[i].T,
        origin="lower",
        extent=(float(field.x[0]), float(field.x[-1]), float(field.y[0]), float(field.y[-1])),
        cmap="RdBu_r",
        vmin=-limit,
        vmax=limit,
        interpolation="nearest",
    )
    for cx, cy in field.contacts:
        ax.plot(cx, cy, "k+", ms=6, mew=1.0)
    return image


def _profile(ax: Any, field: _Field, i: int, limit: float) -> Any:
    """Snapshot ``i`` of a string on ``ax``, w from -limit to limit, the
    contacts dotted; returns the line."""
    (line,) = ax.plot(field.x, field.w[i, :, 0], color="C0", lw=1.2)
    ax.axhline(0.0, color="k", lw=0.5)
    for cx, _ in field.contacts:
        ax.axvline(cx, color="0.5", lw=0.8, ls=":")
    ax.set_ylim(-1.05 * limit, 1.05 * limit)
    ax.grid(alpha=0.3)
    return line


def _field_label(result: Result) -> str:
    return _length_label(result, "w")


def _length_label(result: Result, axis: str) -> str:
    """A length axis's label in the result's units."""
    units = result.stats.get("units")
    return f"{axis} (m)" if units == "si" else f"{axis} (scaled)" if units == "scaled" else axis


def field_snapshots(
    result: Result,
    path: str | os.PathLike[str],
    times: Any | None = None,
    *,
    panels: int = 6,
    window: float | None = None,
    limit: float | None = None,
) -> Path:
    """The boundary's deflection at chosen ``times`` (the nearest recorded
    snapshot to each; default: ``panels`` spread over the run), one panel
    each: a membrane or plate as a map with one colour scale shared by
    every panel (symmetric about w = 0, the largest |w| shown), the contact
    points marked; a string as profiles w(x) on one shared scale.
    ``window`` is the half-width shown around the first chain's contact
    (default: the whole boundary); ``limit`` the largest |w| of the scale
    (default: the largest shown; values beyond it saturate, and the colour
    bar says so). Needs the field table (``output.field = true``);
    ValueError without it."""
    field = _Field(result, window)
    chosen = field.pick(times, panels)
    with journal_style():
        return _snapshots_figure(result, field, chosen, field.scale(chosen, limit), path)


def _snapshots_figure(result: Result, field: _Field, chosen: list[int], scale: tuple[float, str], path: Any) -> Path:
    limit, extend = scale
    n = len(chosen)
    cols = min(n, 3)
    rows = -(-n // cols)
    if field.string:
        fig = Figure(figsize=(3.3 * cols, 2.3 * rows + 0.6), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
        for ax, i in zip(axes, chosen):
            _profile(ax, field, i, limit)
            ax.set_title(f"t = {field.t[i]:.4g}")
        for ax in axes[(rows - 1) * cols :]:
            ax.set_xlabel(_length_label(result, "x"))
        for ax in axes[::cols]:
            ax.set_ylabel(_field_label(result))
        what = "string profiles (dotted: contact points)"
    else:
        span_x = float(np.ptp(field.x))
        aspect = float(np.ptp(field.y)) / span_x if span_x > 0 else 1.0
        fig = Figure(figsize=(3.0 * cols + 1.3, (2.6 * aspect + 0.35) * rows + 0.6), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
        image = None
        for ax, i in zip(axes, chosen):
            image = _map(ax, field, i, limit)
            ax.set_title(f"t = {field.t[i]:.4g}")
        for ax in axes[(rows - 1) * cols :]:
            ax.set_xlabel(_length_label(result, "x"))
        for ax in axes[::cols]:
            ax.set_ylabel(_length_label(result, "y"))
        if image is not None:
            fig.colorbar(
                image, ax=list(axes[:n]), extend=extend, label=f"{_field_label(result)}, one scale for every panel"
            )
        what = "boundary deflection (+: contact points)"
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(_title(result, what))
    return _save(fig, path)


def field_movie(
    result: Result,
    path: str | os.PathLike[str],
    *,
    fps: float = 8.0,
    frames: int = 60,
    window: float | None = None,
    limit: float | None = None,
    dpi: float = 70.0,
) -> Path:
    """An animation of the boundary field, written as a GIF with
    matplotlib's Pillow writer: at most ``frames`` recorded snapshots,
    evenly spaced (all of them when there are fewer), at ``fps`` frames per
    second; a membrane or plate as a map on one colour scale, a string as
    its profile. ``window`` and ``limit`` as in :func:`field_snapshots`
    (the scale is the whole movie's). Needs the field table; ValueError
    without it."""
    from matplotlib.animation import PillowWriter

    if frames < 1:
        raise ValueError(f"frames = {frames}: at least one")
    field = _Field(result, window)
    count = min(frames, field.t.size)
    chosen = sorted({int(round(i)) for i in np.linspace(0, field.t.size - 1, count)})
    top, extend = field.scale(chosen, limit)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    with journal_style():
        fig = Figure(figsize=(4.8, 3.6) if field.string else (4.4, 3.6), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        if field.string:
            line = _profile(ax, field, chosen[0], top)
            ax.set_xlabel(_length_label(result, "x"))
            ax.set_ylabel(_field_label(result))

            def draw(i: int) -> None:
                line.set_ydata(field.w[i, :, 0])
        else:
            image = _map(ax, field, chosen[0], top)
            ax.set_xlabel(_length_label(result, "x"))
            ax.set_ylabel(_length_label(result, "y"))
            fig.colorbar(image, ax=ax, extend=extend, label=_field_label(result))

            def draw(i: int) -> None:
                image.set_data(field.w[i].T)

        # laid out once, for the widest title: the frames then only redraw
        # (the layout engine took half of every frame's time)
        ax.set_title(_title(result, f"t = {max(field.t[chosen], key=lambda t: len(f'{t:.4g}')):.4g}"))
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(target), dpi):
            for i in chosen:
                draw(i)
                ax.set_title(_title(result, f"t = {field.t[i]:.4g}"))
                writer.grab_frame()
    return target
