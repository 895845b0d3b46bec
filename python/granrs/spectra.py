"""Scattering in wavenumber and frequency: spectra of the boundary field.

All functions read the ``field`` table of a :class:`granrs.Result` (record it
with ``output.field = true``, ``output.field_grid = [Nx, Ny]`` and
``output.field_every = n``). The core samples the field on the grid
``x = linspace(0, Lx, Nx)``, ``y = linspace(0, Ly, Ny)`` - edges included, so
the spacing is ``L / (N - 1)`` and ``w = 0`` on the fixed edges.

Conventions (the same in every function here)
---------------------------------------------
* Wavenumbers ``kappa`` (``kx``, ``ky``) are in radians per length unit of
  the tables, frequencies ``omega`` in radians per time unit.
* Transform kernel ``exp(+i omega t - i kappa s)``: a plane wave
  ``cos(kappa0 s - omega0 t)`` with ``kappa0, omega0 > 0`` (travelling
  towards +s) has its peaks at ``(+kappa0, +omega0)`` and
  ``(-kappa0, -omega0)``; a wave travelling towards -s at
  ``(-kappa0, +omega0)`` and ``(+kappa0, -omega0)``. Axes are returned in
  ascending order (zero in the middle), or only ``>= 0`` with ``fold=True``.
* Space: by default (``extension="odd"``) a line of N samples is continued
  antisymmetrically about the fixed edges into one period of length 2L
  (``2 (N - 1)`` samples). This is the natural periodic continuation of a
  field that vanishes on the edges (the modes ``sin(m pi s / L)`` are
  exactly periodic on it), so no spatial window is needed, there is no
  leakage, and the bins fall on the mode wavenumbers ``kappa = m pi / L``,
  ``m = -(N-1) .. N-2``. The grid must resolve the modes (``N - 1 >=`` the
  highest mode number) or they alias. ``extension="none"`` takes the N
  samples as they are, with a Hann window, bins ``2 pi l / (N ds)``.
* Time (f-k spectrum): a Hann window over the selected snapshots; optional
  zero padding (``pad``) only interpolates the frequency axis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .result import Result
    from .scene import Scene

__all__ = [
    "field_array",
    "snapshot",
    "spatial_spectrum",
    "fk_spectrum",
    "ridge",
    "dispersion",
    "wave_speed",
]


# -- the field as an array ----------------------------------------------------


def field_array(result: Result) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The field table as arrays ``(t, x, y, W)`` with ``W[i, j, k]`` the
    displacement at time ``t[i]``, position ``(x[j], y[k])``.

    Raises ValueError if the result has no field table (the scene did not set
    ``output.field = true``) or the table is not a full grid per snapshot.
    """
    frame = result.field if hasattr(result, "field") else None
    if frame is None or frame.height == 0:
        raise ValueError("the result has no field table: run the scene with output.field = true")
    tc = frame["t"].to_numpy()
    xc = frame["x"].to_numpy()
    yc = frame["y"].to_numpy()
    wc = frame["w"].to_numpy()
    t = np.unique(tc)
    x = np.unique(xc)
    y = np.unique(yc)
    if t.size * x.size * y.size != wc.size:
        raise ValueError(f"field table has {wc.size} rows, not {t.size} snapshots x {x.size} x {y.size} grid points")
    W = np.full((t.size, x.size, y.size), np.nan)
    W[np.searchsorted(t, tc), np.searchsorted(x, xc), np.searchsorted(y, yc)] = wc
    if np.isnan(W).any():
        raise ValueError("field table is not a full grid at every snapshot (duplicate or missing rows)")
    return t, x, y, W


def snapshot(result: Result, t: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The recorded snapshot nearest to time ``t``: ``(t_snap, x, y, W[x, y])``."""
    ts, x, y, W = field_array(result)
    i = int(np.argmin(np.abs(ts - t)))
    return float(ts[i]), x, y, W[i]


# -- spatial transforms -------------------------------------------------------


def _spacing(s: np.ndarray, name: str) -> float:
    if s.size < 3:
        raise ValueError(f"need at least 3 grid points along {name}, got {s.size}")
    ds = np.diff(s)
    step = float(ds.mean())
    if not np.allclose(ds, step, rtol=1e-6, atol=0.0):
        raise ValueError(f"the grid along {name} is not uniform")
    return step


def _on_grid(t: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The snapshots without a last one off the grid of the others (the
    run's end, recorded whatever its time)."""
    if t.size >= 4:
        ds = np.diff(t[:-1])
        step = float(ds.mean())
        if np.allclose(ds, step, rtol=1e-6, atol=0.0) and not math.isclose(t[-1] - t[-2], step, rel_tol=1e-6):
            return t[:-1], W[:-1]
    return t, W


def _odd_extension(a: np.ndarray, axis: int) -> np.ndarray:
    """``[a_0, ..., a_{N-1}, -a_{N-2}, ..., -a_1]`` along ``axis``: one period
    (2 (N - 1) samples) of the antisymmetric continuation about both ends."""
    a = np.moveaxis(a, axis, -1)
    ext = np.concatenate([a, -a[..., -2:0:-1]], axis=-1)
    return np.moveaxis(ext, -1, axis)


def _prepare_space(a: np.ndarray, axis: int, extension: str) -> tuple[np.ndarray, float]:
    """``a`` made ready for the FFT along ``axis``, and the sum of squares of
    the spatial weights (for the normalisation)."""
    n = a.shape[axis]
    if extension == "odd":
        ext = _odd_extension(a, axis)
        return ext, float(ext.shape[axis])
    if extension == "none":
        win = np.hanning(n + 2)[1:-1]  # strictly positive Hann weights
        shape = [1] * a.ndim
        shape[axis] = n
        return a * win.reshape(shape), float(np.sum(win**2))
    raise ValueError(f"extension must be 'odd' or 'none', not {extension!r}")


def _fold_axis(values: np.ndarray, axis_values: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Fold an axis onto its absolute values: each bin ``-v`` is added to the
    bin ``+v`` (the unpaired Nyquist bin ``-N/2`` becomes ``+N/2``), so the
    total is kept. Returns the folded values and the ascending axis >= 0."""
    mags = np.abs(axis_values)
    scale = max(float(mags.max()), 1.0)
    keys = np.round(mags / scale * 1e9).astype(np.int64)  # merge +v and -v despite rounding
    _, first, target = np.unique(keys, return_index=True, return_inverse=True)
    moved = np.moveaxis(values, axis, 0)
    out = np.zeros((first.size, *moved.shape[1:]), dtype=moved.dtype)
    np.add.at(out, target.ravel(), moved)
    return np.moveaxis(out, 0, axis), mags[first]


def spatial_spectrum(
    result: Result,
    t: float,
    extension: str = "odd",
    fold: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 2-D spatial amplitude spectrum ``|FFT|`` of the snapshot nearest
    to ``t``: ``(kx, ky, A)`` with ``A[i, j]`` at ``(kx[i], ky[j])``.

    Normalisation: ``A = |sum_x sum_y b(x, y) W(x, y) exp(-i(kx x + ky y))| /
    sum b`` (b = spatial weights: 1 on the odd extension, Hann weights with
    ``extension="none"``). A field ``A0 sin(m pi x/Lx) sin(n pi y/Ly)`` then
    shows as four peaks of height ``A0 / 4`` at ``(+-m pi/Lx, +-n pi/Ly)``;
    with ``fold=True`` the four quadrants are summed onto ``kx, ky >= 0`` and
    the peak is ``A0``. The sign convention is that of the module docstring.
    """
    _, x, y, w = snapshot(result, t)
    return _spatial_spectrum_array(x, y, w, extension=extension, fold=fold)


def _spatial_spectrum_array(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, extension: str = "odd", fold: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dx, dy = _spacing(x, "x"), _spacing(y, "y")
    a, sx = _prepare_space(np.asarray(w, dtype=float), 0, extension)
    a, sy = _prepare_space(a, 1, extension)
    if extension == "none":
        # Normalise by the sum of the weights (amplitude), not of their squares.
        sx = float(np.sum(np.hanning(x.size + 2)[1:-1]))
        sy = float(np.sum(np.hanning(y.size + 2)[1:-1]))
    spec = np.abs(np.fft.fft2(a)) / (sx * sy)
    kx = 2.0 * math.pi * np.fft.fftfreq(a.shape[0], dx)
    ky = 2.0 * math.pi * np.fft.fftfreq(a.shape[1], dy)
    spec = np.fft.fftshift(spec)
    kx, ky = np.fft.fftshift(kx), np.fft.fftshift(ky)
    if fold:
        spec, kx = _fold_axis(spec, kx, 0)
        spec, ky = _fold_axis(spec, ky, 1)
    return kx, ky, spec


# -- frequency-wavenumber spectrum ----------------------------------------------


def _contact_point(result: Result, chain: int = 0) -> tuple[float, float]:
    scene = getattr(result, "scene", None)
    if scene is None:
        raise ValueError("the result carries no scene: give `through` explicitly")
    data = scene.to_dict()
    chains = data.get("chains") or []
    if not 0 <= chain < len(chains):
        raise ValueError(f"the scene has no chain {chain}")
    at = chains[chain].get("at")
    if at is None:
        size = data["boundary"]["size"]
        at = [0.5 * size[0], 0.5 * size[-1]]
    return float(at[0]), float(at[1] if len(at) > 1 else 0.0)


def fk_spectrum(
    result: Result,
    line: str = "x",
    through: Sequence[float] | None = None,
    t_range: Sequence[float] | None = None,
    extension: str = "odd",
    pad: int = 1,
    fold: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frequency-wavenumber power spectrum of the field along one grid
    line: ``(kappa, omega, power)`` with ``power[i, j]`` at
    ``(omega[i], kappa[j])``.

    ``line="x"`` takes the grid line ``y = y0`` (the grid row nearest to
    ``through[1]``) and transforms over x; ``line="y"`` the column
    ``x = x0`` and transforms over y. ``through`` defaults to chain 0's
    contact point. ``t_range = (t0, t1)`` restricts the snapshots used.

    Windowing: Hann in time over the selected snapshots; in space the odd
    extension about the fixed edges (no window, bins on ``m pi / L``) or,
    with ``extension="none"``, a Hann window. ``pad`` >= 1 zero-pads the time
    series to ``pad`` times its length (finer frequency axis, same
    resolution).

    Normalisation: a two-sided power spectral density,
    ``power = |X|^2 dt ds / (sum_t a_t^2 * sum_s b_s^2)`` with ``X`` the
    windowed 2-D DFT (kernel ``exp(+i omega t - i kappa s)``), ``a``, ``b``
    the time and space weights. Then
    ``sum(power) * d_omega * d_kappa / (2 pi)^2`` is the window-weighted mean
    square of w over the line and the time range (Parseval); units are
    ``[w]^2 [length] [time]``. ``fold=True`` sums the four quadrants onto
    ``kappa, omega >= 0`` (the travel direction is then lost). The field is
    real, so ``power(kappa, omega) = power(-kappa, -omega)`` always.

    A run records its last state at ``t_end`` whether or not it falls on the
    snapshot grid (``field_every`` steps); a last snapshot off the grid is
    left out, so that the time axis is uniform.
    """
    t, x, y, W = field_array(result)
    t, W = _on_grid(t, W)
    if through is None:
        through = _contact_point(result)
    if line == "x":
        j = int(np.argmin(np.abs(y - through[1])))
        series, s = W[:, :, j], x
    elif line == "y":
        j = int(np.argmin(np.abs(x - through[0])))
        series, s = W[:, j, :], y
    else:
        raise ValueError(f"line must be 'x' or 'y', not {line!r}")
    if t_range is not None:
        keep = (t >= t_range[0]) & (t <= t_range[1])
        t, series = t[keep], series[keep]
    return _fk_array(t, s, series, extension=extension, pad=pad, fold=fold)


def _fk_array(
    t: np.ndarray,
    s: np.ndarray,
    series: np.ndarray,
    extension: str = "odd",
    pad: int = 1,
    fold: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if t.size < 8:
        raise ValueError(f"need at least 8 snapshots for an f-k spectrum, got {t.size}")
    dt = _spacing(t, "t")
    ds = _spacing(s, "the line")
    if int(pad) < 1:
        raise ValueError(f"pad must be an integer >= 1, got {pad}")
    a_t = np.hanning(t.size + 2)[1:-1]
    data, s_space = _prepare_space(np.asarray(series, dtype=float) * a_t[:, None], 1, extension)
    n_t = int(pad) * t.size
    # exp(+i omega t): n_t * ifft along time; exp(-i kappa s): fft along space.
    spec = np.fft.fft(np.fft.ifft(data, n=n_t, axis=0) * n_t, axis=1)
    power = np.abs(spec) ** 2 * dt * ds / (float(np.sum(a_t**2)) * s_space)
    omega = 2.0 * math.pi * np.fft.fftfreq(n_t, dt)
    kappa = 2.0 * math.pi * np.fft.fftfreq(data.shape[1], ds)
    power = np.fft.fftshift(power)
    omega, kappa = np.fft.fftshift(omega), np.fft.fftshift(kappa)
    if fold:
        power, omega = _fold_axis(power, omega, 0)
        power, kappa = _fold_axis(power, kappa, 1)
    return kappa, omega, power


def ridge(
    kappa: np.ndarray,
    omega: np.ndarray,
    power: np.ndarray,
    min_fraction: float = 1e-3,
    positive_omega: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ridge of an f-k spectrum: for each kappa bin whose total power is
    at least ``min_fraction`` of the strongest bin's, the omega of maximum
    power (over ``omega > 0`` only if ``positive_omega``). Returns
    ``(kappa_kept, omega_peak, bin_power)``."""
    sel = omega > 0 if positive_omega else np.ones(omega.size, dtype=bool)
    p = power[sel]
    om = omega[sel]
    column = p.sum(axis=0)
    keep = column >= min_fraction * column.max() if column.max() > 0 else np.zeros(column.size, dtype=bool)
    peaks = om[np.argmax(p, axis=0)]
    return kappa[keep], peaks[keep], column[keep]


# -- dispersion relations -------------------------------------------------------


def _boundary_of(scene: Any) -> Mapping[str, Any]:
    if hasattr(scene, "scene") and not hasattr(scene, "to_dict"):  # a Result
        scene = scene.scene
    if scene is None:
        raise ValueError("no scene to take the boundary from")
    data = scene.to_dict() if hasattr(scene, "to_dict") else dict(scene)
    return data["boundary"]


def dispersion(kappa: Any, scene: Scene | Mapping[str, Any] | Result) -> np.ndarray:
    """The boundary's free-wave dispersion relation ``omega(kappa) >= 0``
    (radians per time unit, ``kappa`` in radians per length unit, in the
    units of the scene), for ``kappa`` of either sign:

    - membrane: ``omega^2 = (T/rho) kappa^2 + k_f/rho``
    - string:   ``omega^2 = (T/rho) kappa^2 + k_f/rho`` (rho per length)
    - plate:    ``omega^2 = (D/(rho h)) kappa^4 + k_f/(rho h)``

    (``density`` is rho, resp. rho h; ``foundation`` is k_f, default 0.) On a
    rectangle the mode (m, n) lies on it with
    ``kappa^2 = (m pi/Lx)^2 + (n pi/Ly)^2``. ``scene`` is a Scene, a scene
    dict or a Result. ValueError for wall and free boundaries.
    """
    b = _boundary_of(scene)
    kind = b.get("kind")
    if kind not in ("membrane", "string", "plate"):
        raise ValueError(f"a {kind!r} boundary carries no waves (no dispersion relation)")
    k = np.abs(np.asarray(kappa, dtype=float))
    rho = float(b["density"])
    kf = float(b.get("foundation", 0.0) or 0.0)
    if kind in ("membrane", "string"):
        return np.sqrt(float(b["tension"]) / rho * k**2 + kf / rho)
    if kind == "plate":
        return np.sqrt(float(b["bending_stiffness"]) / rho * k**4 + kf / rho)
    raise AssertionError(kind)


def wave_speed(scene: Scene | Mapping[str, Any] | Result) -> float:
    """The front speed ``c = sqrt(T / rho)`` of a membrane or string (the
    foundation does not change it; it is the high-frequency limit of both
    phase and group velocity). ValueError for plates (Kirchhoff plates have
    no finite front speed) and for wall and free boundaries."""
    b = _boundary_of(scene)
    if b.get("kind") in ("membrane", "string"):
        return math.sqrt(float(b["tension"]) / float(b["density"]))
    raise ValueError(f"a {b.get('kind')!r} boundary has no finite wave speed")
