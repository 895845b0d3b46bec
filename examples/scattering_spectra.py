"""Scattering in wavenumber and frequency: membrane snapshots, their spatial
spectra, and the frequency-wavenumber spectrum along the line through the
contact point, with the dispersion relation omega^2 = c^2 kappa^2 + k_f/rho
drawn over it.

    python examples/scattering_spectra.py [--out DIR]      (default results/scattering_spectra)

The scene is the built-in `paper` scene (the reference scene's 20-granule
dimer, eps = 0.5, on the 200 x 200 membrane with c = 1 and k_f/rho = 0.01, in
the paper's modal discretisation: 128 x 128 mode counts, iterative at dt =
0.01) with the field recorded on a 129 x 129 grid (enough to resolve mode 128
without aliasing) every 100 steps (1 time unit; Nyquist pi, above the highest
mode frequency 2.0). The run takes 0.2 s, the whole script ~8 s (idle 2-core
machine).

Writes: the run's tables (energy, interface, field: Parquet) and
summary.json, fk_spectrum.parquet (kappa, omega, power; folded onto
kappa, omega >= 0), ridge.parquet (the omega of maximum power per kappa bin
against the curve), modal_check.parquet (spatial spectrum of the last
snapshot at t = 80 against the modal amplitudes predicted from the recorded contact
force), numbers.json and scattering_spectra.png.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

import granrs

try:
    from granrs import chains, plots, spectra
except ImportError:  # an installed package that predates these modules
    granrs.__path__.append(str(Path(__file__).resolve().parents[1] / "python" / "granrs"))
    from granrs import chains, plots, spectra

NAME = "scattering_spectra"
SNAPSHOT_TIMES = (40.0, 80.0, 120.0)
RIDGE_MIN_FRACTION = 1e-3  # kappa bins with at least this fraction of the strongest bin's power
FRONT_LEVEL = 0.02  # the front: outermost point with |w| >= this fraction of the snapshot's max


def scene() -> granrs.Scene:
    # the paper's modal discretisation (128 x 128 mode counts): the spatial
    # spectrum is checked against the modes' own amplitudes
    return granrs.Scene.builtin("paper").with_values(
        {
            "name": NAME,
            "output.field": True,
            "output.field_grid": [129, 129],
            "output.field_every": 100,
            "output.granules": False,
        }
    )


def front_radius(x: np.ndarray, y: np.ndarray, w: np.ndarray, centre: tuple[float, float]) -> float:
    """The largest distance from ``centre`` at which |w| reaches FRONT_LEVEL
    of its maximum in the snapshot."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    r = np.hypot(X - centre[0], Y - centre[1])
    a = np.abs(w)
    return float(r[a >= FRONT_LEVEL * a.max()].max())


def _disk_factor(z: np.ndarray) -> np.ndarray:
    """2 J1(z)/z by its power series (no scipy needed; fine for z < 10)."""
    from math import factorial

    z = np.asarray(z, dtype=float)
    out = np.zeros_like(z)
    for k in range(40):
        out += (-1) ** k * (z / 2) ** (2 * k) / (factorial(k) * factorial(k + 1))
    return out


def radial_prediction(result: granrs.Result, t_snap: float, kappa: np.ndarray) -> np.ndarray:
    """|q(kappa, t_snap)| of a mode of wavenumber kappa under the centred
    disk load, from the recorded contact force F(tau) of chain 0 (Duhamel):
    4/(rho Lx Ly) |J(kappa a) int F(tau) sin(omega (t - tau)) / omega dtau|
    with J = 2 J1(kappa a)/(kappa a) and omega = omega(kappa)."""
    b = result.scene.to_dict()["boundary"]
    lx, ly = b["size"]
    rho, a = b["density"], b["patch_radius"]
    iface = result.interface.filter(pl.col("chain") == 0).sort("t")
    tau, force = iface["t"].to_numpy(), iface["force"].to_numpy()
    keep = tau <= t_snap
    tau, force = tau[keep], force[keep]
    kappa = np.asarray(kappa, dtype=float)
    omega = spectra.dispersion(kappa, result.scene)
    weights = force * np.gradient(tau)  # trapezoid-like; F vanishes at both ends
    duhamel = np.sin(omega[..., None] * (t_snap - tau)) @ weights / omega
    return np.abs(4.0 / (rho * lx * ly) * _disk_factor(kappa * a) * duhamel)


def modal_prediction(result: granrs.Result, t_snap: float, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    """The folded spatial spectrum the modal model predicts at ``t_snap``:
    the folded odd-extension spectrum of mode (m, n) is |q_mn| (see
    granrs.spectra), and for the centred load only odd m, n are excited,
    each with phi_mn(p) = +-1 and |q_mn| = radial_prediction(kappa_mn)."""
    b = result.scene.to_dict()["boundary"]
    lx, ly = b["size"]
    KX, KY = np.meshgrid(kx, ky, indexing="ij")
    pred = radial_prediction(result, t_snap, np.hypot(KX, KY).ravel()).reshape(KX.shape)
    m = np.rint(KX / (math.pi / lx)).astype(int)
    n = np.rint(KY / (math.pi / ly)).astype(int)
    return np.where((m % 2 == 1) & (n % 2 == 1), pred, 0.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    sc = scene()
    res = granrs.simulate(sc)
    res.write(out, overwrite=True)
    b = sc.to_dict()["boundary"]
    c = spectra.wave_speed(sc)
    omega0 = math.sqrt(b["foundation"] / b["density"])
    centre = tuple(sc.to_dict()["chains"][0]["at"])
    t_onset = chains.contact_onset(res, 0)
    if t_onset is None:
        raise RuntimeError("the chain never touched the membrane")

    # f-k spectrum along x through the contact point, folded (kappa, omega >= 0).
    kappa, omega, power = spectra.fk_spectrum(res, line="x", fold=True)
    d_omega = omega[1] - omega[0]
    kk, w_peak, col = spectra.ridge(kappa, omega, power, min_fraction=RIDGE_MIN_FRACTION)
    curve = spectra.dispersion(kk, sc)
    off_bins = (w_peak - curve) / d_omega
    kappa_grid, omega_grid = np.meshgrid(kappa, omega)
    pl.DataFrame({"kappa": kappa_grid.ravel(), "omega": omega_grid.ravel(), "power": power.ravel()}).write_parquet(
        out / "fk_spectrum.parquet"
    )
    pl.DataFrame(
        {"kappa": kk, "omega_peak": w_peak, "omega_curve": curve, "offset_bins": off_bins, "bin_power": col}
    ).write_parquet(out / "ridge.parquet")

    # Snapshots: front radius against c (t - t_onset).
    t_all, x, y, W = spectra.field_array(res)
    fronts = []
    for i, t in enumerate(t_all):
        if t > t_onset + 10.0 and np.abs(W[i]).max() > 0:
            fronts.append((t, front_radius(x, y, W[i], centre)))
    ft = np.array(fronts)
    inside = ft[:, 1] < 0.5 * b["size"][0] - 5.0  # before the front reaches the edges
    slope, intercept = np.polyfit(ft[inside, 0], ft[inside, 1], 1)

    # Spatial spectrum of the middle snapshot against the modal prediction.
    t_last = spectra.snapshot(res, SNAPSHOT_TIMES[1])[0]
    kx, ky, A = spectra.spatial_spectrum(res, t_last, fold=True)
    A_pred = modal_prediction(res, t_last, kx, ky)
    strong = A_pred > 0.01 * A_pred.max()
    rel = np.abs(A[strong] - A_pred[strong]) / A_pred[strong]
    KX, KY = np.meshgrid(kx, ky, indexing="ij")
    pl.DataFrame(
        {"kx": KX.ravel(), "ky": KY.ravel(), "measured": A.ravel(), "predicted": A_pred.ravel()}
    ).write_parquet(out / "modal_check.parquet")

    numbers = {
        "wave_speed_c": c,
        "cutoff_omega0": omega0,
        "t_onset": t_onset,
        "transmitted_fraction": res.summary["transmitted_fraction"],
        "energy_error": res.summary["energy_error"],
        "modes": res.summary["modes"],
        "fk_d_omega": float(d_omega),
        "fk_d_kappa": float(kappa[1] - kappa[0]),
        "ridge_bins": int(kk.size),
        "ridge_kappa_max": float(kk.max()),
        "ridge_offset_bins_max": float(np.abs(off_bins).max()),
        "ridge_offset_bins_median": float(np.median(np.abs(off_bins))),
        "ridge_omega_at_lowest_kappa": float(w_peak[np.argmin(kk)]),
        "lowest_kappa": float(kk.min()),
        "front_speed_fit": float(slope),
        "front_intercept": float(intercept),
        "front_fit_points": int(inside.sum()),
        "modal_check_t": t_last,
        "modal_check_bins": int(strong.sum()),
        "modal_check_rel_error_max": float(rel.max()),
        "modal_check_rel_error_median": float(np.median(rel)),
        "run_seconds": res.summary["wall_seconds"],
    }

    # -- figure ---------------------------------------------------------------
    with plots.journal_style():
        fig = Figure(figsize=(13.0, 8.4), layout="constrained")
        FigureCanvasAgg(fig)
        # room between a colour bar's label and the next panel's axis label
        fig.get_layout_engine().set(wspace=0.08)
        grid = fig.add_gridspec(2, 3)
        vmax = max(np.abs(spectra.snapshot(res, t)[3]).max() for t in SNAPSHOT_TIMES)
        circle = np.linspace(0, 2 * np.pi, 200)
        for k, t in enumerate(SNAPSHOT_TIMES):
            ax = fig.add_subplot(grid[0, k])
            ts, xs, ys, w = spectra.snapshot(res, t)
            im = ax.imshow(
                w.T, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="RdBu_r", vmin=-vmax, vmax=vmax
            )
            r = c * (ts - t_onset)
            ax.plot(centre[0] + r * np.cos(circle), centre[1] + r * np.sin(circle), "k:", lw=0.8)
            ax.set_xlim(xs[0], xs[-1])
            ax.set_ylim(ys[0], ys[-1])
            ax.set_title(f"membrane displacement at t = {ts:.0f}")
            ax.set_xlabel("x (scaled)")
            ax.set_ylabel("y (scaled)")
            fig.colorbar(im, ax=ax, shrink=0.85, label="w (scaled)")
        fig.axes[0].text(0.03, 0.03, "dotted: r = c (t - t_onset)", transform=fig.axes[0].transAxes, fontsize=9)

        ax = fig.add_subplot(grid[1, 0])
        kr = np.hypot(KX, KY)
        sel = A_pred > 1e-4 * A_pred.max()
        k_line = np.linspace(1e-3, kr[sel].max(), 1500)
        pred_line = radial_prediction(res, t_last, k_line)
        ax.semilogy(k_line, pred_line, "-", lw=0.7, color="C3", label="modal prediction from F(t)")
        ax.semilogy(kr[sel], A[sel], ".", ms=2.5, color="k", label="measured, odd (m, n)")
        ax.set_ylim(A[sel].min() * 0.3, A.max() * 60)  # headroom for the legend
        ax.set_xlabel(r"$\kappa = |(k_x, k_y)|$ (rad / scaled length)")
        ax.set_ylabel("|FFT of w| (scaled)")
        ax.set_title(f"spatial spectrum of the snapshot t = {t_last:.0f}")
        ax.legend(loc="upper right")

        ax = fig.add_subplot(grid[1, 1])
        ts = spectra.snapshot(res, SNAPSHOT_TIMES[1])[0]
        kx2, ky2, A2 = spectra.spatial_spectrum(res, SNAPSHOT_TIMES[1], fold=True)
        # A centred load excites odd (m, n) only: show those bins.
        rows_, cols_ = A2.max(axis=1) > 1e-9 * A2.max(), A2.max(axis=0) > 1e-9 * A2.max()
        rows_ &= kx2 <= 1.2
        cols_ &= ky2 <= 1.2
        image = ax.pcolormesh(
            kx2[rows_],
            ky2[cols_],
            A2[np.ix_(rows_, cols_)].T + 1e-300,
            norm=LogNorm(vmin=A2.max() * 1e-4, vmax=A2.max()),
            cmap="magma",
            shading="nearest",
        )
        ax.set_xlabel("$k_x$ (rad / scaled length)")
        ax.set_ylabel("$k_y$ (rad / scaled length)")
        ax.set_title(f"|FFT| (folded) of the snapshot t = {ts:.0f}")
        fig.colorbar(image, ax=ax, shrink=0.85, label="|FFT of w| (scaled)")

        ax = fig.add_subplot(grid[1, 2])
        shown = power.max(axis=0) > 1e-9 * power.max()  # odd-m columns (centred load)
        pmax = power.max()
        image = ax.pcolormesh(
            kappa[shown],
            omega,
            power[:, shown] + 1e-300,
            norm=LogNorm(vmin=pmax * 1e-6, vmax=pmax),
            cmap="viridis",
            shading="nearest",
        )
        kline = np.linspace(0, kappa.max(), 400)
        ax.plot(kline, spectra.dispersion(kline, sc), "w--", lw=1.0, label=r"$\omega^2 = c^2 \kappa^2 + k_f/\rho$")
        ax.plot(kk, w_peak, "r.", ms=3, label="ridge (max power per kappa)")
        ax.set_xlim(0, 1.3)
        ax.set_ylim(0, 1.5)
        ax.set_xlabel(r"$\kappa$ along x (rad / scaled length)")
        ax.set_ylabel(r"$\omega$ (rad / scaled time)")
        ax.set_title("f-k power, line y = 100 through the contact")
        ax.legend(loc="upper left", facecolor="0.25", labelcolor="w", framealpha=0.9)
        fig.colorbar(image, ax=ax, shrink=0.85, label="power (scaled)")
        fig.suptitle(
            f"reference scene: dimer eps = 0.5 on the membrane (c = {c:g}, sqrt(k_f/rho) = {omega0:g}), "
            f"{res.summary['modes']} modes",
        )
        fig.savefig(out / f"{NAME}.png", dpi=90)

    numbers["script_seconds"] = time.perf_counter() - started
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    for key, value in numbers.items():
        print(f"{key:32s} {value:.6g}" if isinstance(value, float) else f"{key:32s} {value}")
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
