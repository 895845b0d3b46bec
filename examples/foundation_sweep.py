"""Residual energy in the membrane versus the stiffness of its elastic
foundation, over six decades: is the relation inverse?

    python examples/foundation_sweep.py [--out DIR] [--quick]
                                         (default DIR: results/foundation_sweep)

Base scene: the built-in reference scene (a 20-granule heavy-first dimer,
V0 = 1, on the centre of the 200 x 200 membrane, T = rho = 0.1, 128 x 128
mode counts, disk load a = 2, t_end = 150), swept over the Winkler
foundation k_f = 1e-5 ... 10 (25 values, 4 a decade, plus k_f = 0) for
three mass ratios: eps = 0.5 (the reference), 0.34 (near the dimer's first
anti-resonance) and 1 (homogeneous chain). The residual boundary energy is
the membrane's energy at t_end (the transmitted fraction of E_in: with no
damping it stays in the membrane once the chain has left). Residuals below
the runs' energy error (max |E(t) - E(0)| / E_in, ~2e-5) are shaded: the
boundary side is exact (flux error < 1e-6), but the chain's step error is
then larger than what the membrane kept.

The foundation matters once the membrane's cut-off frequency
omega_c = sqrt(k_f / rho) reaches the frequency of the impact,
omega_i = pi / t_c (t_c: the core's estimate of the Hertz contact time of
the first impact), i.e. from k_f* = rho omega_i^2 on; the figure marks it.

Writes: sweep/ (summary.parquet, the sweep table), residual.parquet
(eps, k_f, residual fraction, local log-log slope), numbers.json and
foundation_sweep.png. About 15 s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import granrs
from granrs import plots

#: The study runs on the paper's own discretisation (128 x 128 mode counts,
#: iterative at dt = 0.01; `granrs show paper`), the scene its numbers and
#: figure in docs/studies were measured on.
PAPER = "paper"

NAME = "foundation_sweep"
KF = "boundary.foundation"
EPS = "chains.0.mass_ratio"
MASS_RATIOS = (0.5, 0.34, 1.0)


def base_scene() -> granrs.Scene:
    return granrs.Scene.builtin(PAPER).with_values({"name": NAME, "output.granules": False})


def local_slopes(kf: np.ndarray, e: np.ndarray) -> np.ndarray:
    """d ln E / d ln k_f by central differences (one-sided at the ends)."""
    return np.gradient(np.log(e), np.log(kf))


def figure(res: pl.DataFrame, zero: dict[float, float], kstar: dict[float, float], error: float, path: Path) -> None:
    with plots.journal_style():
        _figure(res, zero, kstar, error, path)


def _figure(res: pl.DataFrame, zero: dict[float, float], kstar: dict[float, float], error: float, path: Path) -> None:
    fig = Figure(figsize=(11, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, sharex=True)
    for i, eps in enumerate(zero):
        rows = res.filter(pl.col("eps") == eps).sort("k_f")
        color = f"C{i}"
        ax1.loglog(rows["k_f"], rows["residual_fraction"], "o-", ms=3, color=color, label=f"eps = {eps:g}")
        ax1.axhline(zero[eps], color=color, lw=0.6, ls=":")
        ax1.axvline(kstar[eps], color=color, lw=0.6, ls="--")
        ax2.semilogx(rows["k_f"], rows["slope"], "o-", ms=3, color=color)
    ax1.axhspan(res["residual_fraction"].min() / 3, error, color="0.85", zorder=0, label="below the runs' energy error")
    # the marked lines, one entry each (their colour is the mass ratio's)
    ax1.plot([], [], color="0.3", lw=0.8, ls=":", label="residual at $k_f = 0$ (colour: eps)")
    ax1.plot([], [], color="0.3", lw=0.8, ls="--", label=r"$k_f^* = \rho\,(\pi / t_c)^2$ (colour: eps)")
    ax1.set_xlabel("foundation stiffness $k_f$ (scaled)")
    ax1.set_ylabel("residual boundary energy / $E_{in}$")
    ax1.set_title("membrane energy at $t_{end}$")
    ax2.axhline(-1.0, color="0.4", lw=0.8, ls="-.", label="slope -1: $E \\propto 1/k_f$")
    ax2.axhline(0.0, color="0.7", lw=0.6)
    ax2.set_xlabel("foundation stiffness $k_f$ (scaled)")
    ax2.set_ylabel("local slope d ln E / d ln $k_f$")
    ax2.set_title("how inverse: the local log-log slope")
    # below the panels, where they cover no data
    handles = ax1.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="outside lower center", ncol=3)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 7 values of k_f, one mass ratio")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    kfs = np.logspace(-5, 1, 7 if args.quick else 25)
    mass_ratios = MASS_RATIOS[:1] if args.quick else MASS_RATIOS
    values = [0.0, *(float(k) for k in kfs)]
    table = granrs.sweep(
        base_scene(), {EPS: list(mass_ratios), KF: values}, out=out / "sweep", progress=sys.stderr.isatty()
    )
    failed = table.filter(pl.col("error").is_not_null())
    if failed.height:
        print(f"{failed.height} points failed: {failed['error'].to_list()[:3]}", file=sys.stderr)
    ok = table.filter(pl.col("error").is_null())
    rho = base_scene().get("boundary.density")

    frames: list[pl.DataFrame] = []
    zero: dict[float, float] = {}
    kstar: dict[float, float] = {}
    per_eps: dict[str, Any] = {}
    for eps in mass_ratios:
        rows = ok.filter(pl.col(EPS) == eps).sort(KF)
        zero[eps] = float(rows.filter(pl.col(KF) == 0.0)["transmitted_fraction"][0])
        positive = rows.filter(pl.col(KF) > 0.0)
        k = positive[KF].to_numpy()
        e = positive["transmitted_fraction"].to_numpy()
        slope = local_slopes(k, e)
        t_contact = float(positive["contact_time"][0])
        kstar[eps] = rho * (math.pi / t_contact) ** 2
        frames.append(pl.DataFrame({"eps": eps, "k_f": k, "residual_fraction": e, "slope": slope}))
        decreasing = np.diff(e) < 0
        # from which k_f on does the residual energy only fall?
        tail = len(decreasing)
        while tail > 0 and decreasing[tail - 1]:
            tail -= 1
        steepest = int(np.argmin(slope))
        half = next((float(kk) for kk, ee in zip(k, e) if ee < 0.5 * zero[eps]), None)
        per_eps[f"{eps:g}"] = {
            "residual_at_kf_0": zero[eps],
            "residual": {f"{kk:.3g}": float(ee) for kk, ee in zip(k, e)},
            "decreasing_steps": int(decreasing.sum()),
            "steps": int(decreasing.size),
            "monotonic_from_kf": float(k[tail]),
            "kf_half": half,
            "kf_star": kstar[eps],
            "contact_time": t_contact,
            "steepest_slope": float(slope[steepest]),
            "steepest_at_kf": float(k[steepest]),
            "slope_per_decade": {
                f"{k[i]:.0e}-{k[i + 4]:.0e}": float(np.log10(e[i + 4] / e[i])) for i in range(0, len(k) - 4, 4)
            }
            if not args.quick
            else {},
            "energy_error_max": float(rows["energy_error"].max()),
        }
    res = pl.concat(frames)
    res.write_parquet(out / "residual.parquet")
    numbers = {"mass_ratios": per_eps, "rho": rho, "wall_seconds": time.perf_counter() - started}
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(res, zero, kstar, float(ok["energy_error"].max()), out / f"{NAME}.png")

    for eps in mass_ratios:
        n = per_eps[f"{eps:g}"]
        print(
            f"eps = {eps:g}: residual {n['residual_at_kf_0']:.3f} at k_f = 0; falls at {n['decreasing_steps']} of "
            f"{n['steps']} steps, at every step from k_f = {n['monotonic_from_kf']:.2g}; half of the k_f = 0 value "
            f"at k_f = {n['kf_half']}; k_f* = {n['kf_star']:.3g}; steepest slope {n['steepest_slope']:.2f} "
            f"at k_f = {n['steepest_at_kf']:.2g}"
        )
        for span, s in n["slope_per_decade"].items():
            print(f"    decade {span}: log10 change {s:+.2f}")
    print(f"wrote {out}/ in {numbers['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
