"""Spectra of the boundary field (granrs.spectra): conventions on synthetic
fields, then the physics - the f-k ridge of a linear impulse on a membrane
lies on the dispersion curve omega^2 = c^2 kappa^2 + k_f/rho.

Runs in about a second (a 40 x 40 membrane, 64 x 64 mode counts)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import polars as pl
import pytest

import granrs

try:
    from granrs import spectra
except ImportError:  # an installed package built before spectra.py existed
    granrs.__path__.append(str(Path(__file__).resolve().parents[1] / "python" / "granrs"))
    from granrs import spectra


def fake_result(t, x, y, W, scene=None):
    """A stand-in for a Result with only a field table (rows t, x, y, w)."""
    T, X, Y = np.meshgrid(t, x, y, indexing="ij")
    frame = pl.DataFrame({"t": T.ravel(), "x": X.ravel(), "y": Y.ravel(), "w": np.asarray(W).ravel()})
    return SimpleNamespace(field=frame, scene=scene)


# -- conventions on synthetic fields -------------------------------------------


def test_field_array_round_trip():
    t = np.array([0.0, 1.0, 2.0])
    x = np.linspace(0, 4, 5)
    y = np.linspace(0, 2, 3)
    W = np.random.default_rng(0).normal(size=(3, 5, 3))
    frame = fake_result(t, x, y, W).field.sample(fraction=1.0, shuffle=True, seed=1)
    tt, xx, yy, WW = spectra.field_array(SimpleNamespace(field=frame))
    assert np.array_equal(tt, t) and np.array_equal(xx, x) and np.array_equal(yy, y)
    assert np.array_equal(WW, W)
    with pytest.raises(ValueError, match="no field table"):
        spectra.field_array(SimpleNamespace(field=None))


def test_spatial_spectrum_of_a_mode():
    lx, ly, nx, ny = 20.0, 10.0, 33, 17
    x, y = np.linspace(0, lx, nx), np.linspace(0, ly, ny)
    m, n, amp = 3, 2, 0.7
    mode = amp * np.outer(np.sin(m * np.pi * x / lx), np.sin(n * np.pi * y / ly))
    res = fake_result(np.array([0.0, 1.0]), x, y, np.stack([0 * mode, mode]))
    kx, ky, A = spectra.spatial_spectrum(res, 1.0)
    # Bins on the mode wavenumbers m pi / L, four peaks of amp / 4.
    assert np.allclose(np.diff(kx), np.pi / lx) and np.allclose(np.diff(ky), np.pi / ly)
    peaks = np.argwhere(A > 0.5 * A.max())
    found = {(round(kx[i] / (np.pi / lx)), round(ky[j] / (np.pi / ly))) for i, j in peaks}
    assert found == {(m, n), (-m, n), (m, -n), (-m, -n)}
    assert A.max() == pytest.approx(amp / 4, rel=1e-12)
    kx, ky, A = spectra.spatial_spectrum(res, 1.0, fold=True)
    i, j = np.unravel_index(np.argmax(A), A.shape)
    assert kx[i] == pytest.approx(m * np.pi / lx) and ky[j] == pytest.approx(n * np.pi / ly)
    assert A[i, j] == pytest.approx(amp, rel=1e-12)
    # Without the odd extension: Hann window, the peak on the nearest bins.
    kx, ky, A = spectra.spatial_spectrum(res, 1.0, extension="none", fold=True)
    i, j = np.unravel_index(np.argmax(A), A.shape)
    assert abs(kx[i] - m * np.pi / lx) <= kx[1] - kx[0]
    assert abs(ky[j] - n * np.pi / ly) <= ky[1] - ky[0]


def test_fk_sign_convention_and_parseval():
    # cos(k0 x - w0 t), travelling towards +x: peaks at (+k0, +w0), (-k0, -w0).
    lx, nx, nt, dt = 30.0, 61, 200, 0.1
    x = np.linspace(0, lx, nx)
    t = dt * np.arange(nt)
    k0 = 2 * np.pi * 6 / (nx * (x[1] - x[0]))
    w0 = 2 * np.pi * 25 / (nt * dt)
    W = np.cos(k0 * x[None, :] - w0 * t[:, None])
    kappa, omega, P = spectra._fk_array(t, x, W, extension="none")
    peaks = np.argwhere(P > 0.5 * P.max())
    found = {(round(kappa[j] / k0), round(omega[i] / w0)) for i, j in peaks}
    assert found == {(1, 1), (-1, -1)}
    # Parseval on the odd extension: sum P dk dw / (2 pi)^2 = the
    # window-weighted mean square over the line and the record.
    rng = np.random.default_rng(3)
    W = rng.normal(size=(nt, nx))
    W[:, 0] = W[:, -1] = 0.0
    kappa, omega, P = spectra._fk_array(t, x, W, pad=2)
    a = np.hanning(nt + 2)[1:-1]
    mean_square = np.sum(a[:, None] ** 2 * W**2) * 2 / (np.sum(a**2) * 2 * (nx - 1))
    total = P.sum() * (kappa[1] - kappa[0]) * (omega[1] - omega[0]) / (2 * np.pi) ** 2
    assert total == pytest.approx(mean_square, rel=1e-10)
    kappa_f, omega_f, P_f = spectra._fk_array(t, x, W, pad=2, fold=True)
    assert kappa_f[0] == 0.0 and omega_f[0] == 0.0 and np.all(kappa_f >= 0) and np.all(omega_f >= 0)
    assert P_f.sum() == pytest.approx(P.sum(), rel=1e-12)


def test_dispersion_relations():
    k = np.array([-1.0, 0.0, 0.5, 2.0])
    membrane = {"boundary": {"kind": "membrane", "tension": 2.0, "density": 0.5, "foundation": 0.2}}
    assert np.allclose(spectra.dispersion(k, membrane), np.sqrt(4.0 * k**2 + 0.4))
    string = {"boundary": {"kind": "string", "tension": 1.0, "density": 4.0}}
    assert np.allclose(spectra.dispersion(k, string), 0.5 * np.abs(k))
    plate = {"boundary": {"kind": "plate", "bending_stiffness": 3.0, "density": 0.3, "foundation": 0.03}}
    assert np.allclose(spectra.dispersion(k, plate), np.sqrt(10.0 * k**4 + 0.1))
    assert spectra.wave_speed(membrane) == pytest.approx(2.0)
    with pytest.raises(ValueError):
        spectra.dispersion(k, {"boundary": {"kind": "wall"}})
    with pytest.raises(ValueError):
        spectra.wave_speed(plate)
    # The mode frequencies of a scene lie on the curve.
    scene = granrs.Scene.reference()
    kappa = np.hypot(3 * np.pi / 200.0, 5 * np.pi / 200.0)
    assert spectra.dispersion(kappa, scene) == pytest.approx(math.sqrt(kappa**2 + 0.01))


# -- physics -----------------------------------------------------------------------

L, MODES = 40.0, 64
TENSION, DENSITY, FOUNDATION = 2.0, 0.5, 0.5  # c = 2, k_f / rho = 1


def impulse_scene(field_grid, t_end=30.0, modes=MODES):
    """A light, stiff granule bouncing off the membrane in ~0.01 time units:
    an impulse, flat in frequency far beyond the highest mode (omega ~ 10),
    and a linear excitation of the membrane. By t_end = 30 the waves have
    been reflected by the edges several times; that does not matter, every
    mode (m pi/L, omega_mn) lies on or just above the curve. The contact
    point is off-centre in x so that every m is excited, on the centre line
    in y (odd n only)."""
    return granrs.Scene.from_dict(
        {
            "units": "scaled",
            "t_end": t_end,
            "boundary": {
                "kind": "membrane",
                "size": [L, L],
                "density": DENSITY,
                "tension": TENSION,
                "foundation": FOUNDATION,
                "modes": [modes, modes],
                "load": "disk",
                "patch_radius": 0.3,
            },
            "chains": [
                {
                    "kind": "homogeneous",
                    "granules": 1,
                    "heavy_mass": 1e-3,
                    "stiffness": 1.0,
                    "boundary_stiffness": 1e3,
                    "at": [0.43 * L, 0.5 * L],
                    "velocity": 1.0,
                }
            ],
            "solver": {"method": "iterative", "dt": 5e-4},
            "output": {"every": 100, "granules": False, "field": True, "field_grid": field_grid, "field_every": 100},
        }
    )


@pytest.fixture(scope="module")
def impulse_result():
    # Nx - 1 = 64 >= the highest mode number: no spatial aliasing along x;
    # field every 0.05 time units: Nyquist pi/0.05 = 63 >> omega_max ~ 10.
    return granrs.simulate(impulse_scene([MODES + 1, 5]))


def test_impulse_is_linear_and_short(impulse_result):
    s = impulse_result.summary
    assert s["contact_time"] < 0.05
    assert s["energy_error"] < 0.01
    assert s["transmitted_fraction"] < 0.05  # the granule bounces off


def test_fk_ridge_on_the_dispersion_curve(impulse_result):
    scene = impulse_result.scene
    kappa, omega, power = spectra.fk_spectrum(impulse_result, line="x")
    d_omega = omega[1] - omega[0]
    assert d_omega == pytest.approx(2 * np.pi / (impulse_result.field["t"].unique().len() * 0.05), rel=1e-9)
    kk, w_peak, _ = spectra.ridge(kappa, omega, power, min_fraction=1e-3)
    assert kk.size >= 100  # both signs of kappa, up to m = 64
    assert kk.max() > 4.5
    curve = spectra.dispersion(kk, scene)
    off = np.abs(w_peak - curve) / d_omega
    assert off.max() <= 1.0, list(zip(kk[off > 1.0], w_peak[off > 1.0], curve[off > 1.0]))
    # Zero padding (x4) interpolates the frequency axis: the ridge is then
    # within a quarter of an unpadded bin of the curve (measured: 0.13).
    kappa4, omega4, power4 = spectra.fk_spectrum(impulse_result, line="x", pad=4)
    kk4, w_peak4, _ = spectra.ridge(kappa4, omega4, power4, min_fraction=1e-3)
    assert np.abs(w_peak4 - spectra.dispersion(kk4, scene)).max() <= 0.25 * d_omega
    # The ridge is sharp enough to see the foundation: at the smallest kappa
    # the curve without it is several bins away.
    i = int(np.argmin(np.abs(kk)))
    no_foundation = math.sqrt(TENSION / DENSITY) * abs(kk[i])
    assert abs(w_peak[i] - no_foundation) > 3 * d_omega
    assert w_peak.min() > math.sqrt(FOUNDATION / DENSITY) - d_omega


def test_fk_leaves_out_a_last_snapshot_off_the_grid():
    # t_end = 1.23 is not on the grid of snapshots every 0.05: the run's end
    # is recorded anyway (t = 1.23 after 1.20); the f-k spectrum drops it
    # and keeps the uniform 0.05 grid (the reference scene's presets end
    # off their grid, which made examples/scattering_spectra.py fail)
    scene = impulse_scene([MODES + 1, 5]).with_values({"t_end": 1.23})
    res = granrs.simulate(scene)
    t = res.field["t"].unique().sort().to_numpy()
    assert t[-1] == pytest.approx(1.23) and t[-2] == pytest.approx(1.20)
    kappa, omega, power = spectra.fk_spectrum(res, line="x")
    assert omega.size == t.size - 1
    assert omega[1] - omega[0] == pytest.approx(2 * np.pi / ((t.size - 1) * 0.05), rel=1e-9)


def test_fk_along_y_axes(impulse_result):
    # The recorded grid has only 5 points in y (the x-line is the physics
    # test); here only the shape and the axes of a y-line are checked.
    kappa, omega, power = spectra.fk_spectrum(impulse_result, line="y", fold=True)
    assert power.shape == (omega.size, kappa.size)
    assert kappa[0] == 0.0 and np.allclose(np.diff(kappa), np.pi / L)


def test_spatial_spectrum_of_a_single_mode_run():
    # One mode kept (counts [1, 1]) on a 20 x 10 rectangle: the field is
    # q(t) sin(pi x/20) sin(pi y/10); its spectrum peaks at (pi/20, pi/10).
    scene = granrs.Scene.from_dict(
        {
            "units": "scaled",
            "t_end": 5.0,
            "boundary": {
                "kind": "membrane",
                "size": [20.0, 10.0],
                "density": 1.0,
                "tension": 1.0,
                "foundation": 0.0,
                "modes": [1, 1],
                "load": "disk",
                "patch_radius": 0.5,
            },
            "chains": [{"kind": "homogeneous", "granules": 1, "heavy_mass": 1.0, "at": [7.0, 4.0], "velocity": 1.0}],
            "solver": {"dt": 0.01},
            "output": {"field": True, "field_grid": [21, 11], "field_every": 50},
        }
    )
    res = granrs.simulate(scene)
    t_snap, x, y, w = spectra.snapshot(res, 4.0)
    assert abs(t_snap - 4.0) <= 0.25
    kx, ky, A = spectra.spatial_spectrum(res, 4.0, fold=True)
    i, j = np.unravel_index(np.argmax(A), A.shape)
    assert kx[i] == pytest.approx(np.pi / 20.0) and ky[j] == pytest.approx(np.pi / 10.0)
    # All of it is in that bin, with the mode's amplitude.
    assert A[i, j] == pytest.approx(np.abs(w).max(), rel=1e-9)
    assert np.sort(A.ravel())[-2] < 1e-9 * A[i, j]
