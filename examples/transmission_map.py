"""A map of the energy a dimer chain transmits into the reference membrane,
over its mass ratio and the membrane's foundation stiffness: one sweep of
10^4 points.

    python examples/transmission_map.py [--out DIR] [--eps N] [--kf N] [--t-end T] [--quick]
                                        (default DIR: results/transmission_map)

Base scene: the built-in reference scene's system (a 20-granule heavy-first
dimer, V0 = 1, on the centre of the 200 x 200 membrane, T = rho = 0.1, disk
load a = 2, t_end = 150, dt = 0.01) with its boundary as exact contact
responses (``representation = "response"``: no modes, no truncation; the
iterative scheme). Swept: eps = m_light / m_heavy over 0.05 ... 1 (``--eps``
values, default 100) x the Winkler foundation k_f over 1e-5 ... 10
(``--kf`` values on a log scale, default 100): 10^4 points, one
``granrs.sweep`` run in chunks in the core. The foundation is a boundary
key, so the points of one k_f run together and share its response kernel.

Marked on the map: the dimer's anti-resonance mass ratios, where the
leading pulse travels undistorted (docs/studies/mass_ratio.md, a
100-granule chain with a free end: eps = 0.3402, 0.1545, 0.0898, 0.0611),
and the inverse foundation trend: for each eps the k_f at which the
transmitted fraction has fallen to half its value at the smallest k_f, and
k_f* = rho (pi / t_c)^2 (t_c: the core's estimate of the first impact's
contact time), where the membrane's cut-off frequency reaches the impact's
(docs/studies/foundation.md).

Writes: sweep/ (the sweep folder: summary parts and summary.parquet),
map.parquet (eps, k_f, transmitted fraction), numbers.json (the half-value
k_f per eps, the grid, the run time) and transmission_map.png.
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
from matplotlib.figure import Figure

import granrs
from granrs import plots

NAME = "transmission_map"
EPS = "chains.0.mass_ratio"
KF = "boundary.foundation"
#: The dimer's anti-resonances (docs/studies/mass_ratio.md).
ANTI_RESONANCES = (0.3402, 0.1545, 0.0898, 0.0611)


def base_scene(t_end: float) -> granrs.Scene:
    given = granrs.Scene.reference().to_dict(defaults=False)
    given["boundary"].pop("modes", None)
    given["boundary"]["representation"] = "response"
    # the paper's integration, stated here so that no preset changes it
    given["solver"] = {"method": "iterative", "dt": 0.01}
    given["output"] = {"every": 10}
    given.update(name=NAME, t_end=t_end)
    return granrs.Scene(given)


def half_values(grid: pl.DataFrame) -> pl.DataFrame:
    """For each eps, the smallest k_f at which the transmitted fraction is
    below half its value at the smallest k_f (null if it never is)."""
    rows = []
    for eps, group in grid.sort("k_f").group_by("eps", maintain_order=True):
        t = group["transmitted_fraction"].to_numpy()
        k = group["k_f"].to_numpy()
        below = np.flatnonzero(t < 0.5 * t[0])
        rows.append({"eps": eps[0], "kf_half": float(k[below[0]]) if below.size else None})
    return pl.DataFrame(rows).sort("eps")


def figure(grid: pl.DataFrame, half: pl.DataFrame, kstar: pl.DataFrame, seconds: float, path: Path) -> None:
    with plots.journal_style():
        fig = Figure(figsize=(8.5, 5.6), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        eps = np.sort(grid["eps"].unique().to_numpy())
        kf = np.sort(grid["k_f"].unique().to_numpy())
        z = grid.sort(["k_f", "eps"])["transmitted_fraction"].to_numpy().reshape(kf.size, eps.size)
        # a linear scale: the mass ratio's structure lives between 0.4 and 0.9
        mesh = ax.pcolormesh(eps, kf, z, shading="nearest", vmin=0.0, vmax=float(z.max()), cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="transmitted fraction of $E_{in}$ at $t_{end}$")
        ax.set_yscale("log")
        for i, a in enumerate(ANTI_RESONANCES):
            if eps.min() <= a <= eps.max():
                ax.axvline(
                    a, color="white", lw=0.9, ls="--", label="anti-resonances (100-granule chain)" if i == 0 else None
                )
        ok = half.drop_nulls()
        ax.plot(ok["eps"], ok["kf_half"], color="orangered", lw=1.6, label="half the smallest-$k_f$ transmission")
        ax.plot(kstar["eps"], kstar["kf_star"], color="white", lw=1.0, ls=":", label=r"$k_f^* = \rho\,(\pi/t_c)^2$")
        ax.set_xlabel("mass ratio eps = $m_{light} / m_{heavy}$")
        ax.set_ylabel("foundation stiffness $k_f$ (scaled)")
        ax.set_title(f"{grid.height} points, {seconds:.0f} s on this machine")
        ax.legend(loc="lower left", fontsize=8, framealpha=0.6)
        fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--eps", type=int, default=100, help="mass ratios (default 100)")
    parser.add_argument("--kf", type=int, default=100, help="foundation stiffnesses (default 100)")
    parser.add_argument("--t-end", type=float, default=150.0, help="duration of each run (default 150)")
    parser.add_argument("--workers", type=int, default=None, help="worker threads (default: one per core)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 4 x 4 points, t_end = 20")
    parser.add_argument("--plot-only", action="store_true", help="redraw the figure from map.parquet and numbers.json")
    args = parser.parse_args(argv)
    if args.plot_only:
        out = Path(args.out)
        numbers = json.loads((out / "numbers.json").read_text(encoding="utf-8"))
        grid = pl.read_parquet(out / "map.parquet")
        kstar = pl.DataFrame(
            {"eps": [float(e) for e in numbers["kf_star"]], "kf_star": list(numbers["kf_star"].values())}
        )
        figure(grid, half_values(grid), kstar, numbers["sweep_seconds"], out / f"{NAME}.png")
        return 0
    if args.quick:
        args.eps, args.kf, args.t_end = 4, 4, 20.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    scene = base_scene(args.t_end)
    values = {EPS: np.linspace(0.05, 1.0, args.eps).tolist(), KF: np.geomspace(1e-5, 10.0, args.kf).tolist()}
    table = granrs.sweep(scene, values, out=out / "sweep", progress=sys.stderr.isatty(), workers=args.workers)
    seconds = time.perf_counter() - started
    failed = table.filter(pl.col("status") != "ok")
    if failed.height:
        print(f"{failed.height} points failed: {failed['error'].to_list()[:3]}", file=sys.stderr)
        return 1
    grid = table.select(pl.col(EPS).alias("eps"), pl.col(KF).alias("k_f"), "transmitted_fraction")
    grid.write_parquet(out / "map.parquet")
    half = half_values(grid)
    rho = scene.get("boundary.density")
    kstar = (
        table.group_by(EPS)
        .agg(pl.col("contact_time").first())
        .sort(EPS)
        .select(pl.col(EPS).alias("eps"), (rho * (math.pi / pl.col("contact_time")) ** 2).alias("kf_star"))
    )
    core = float(table["wall_seconds"].sum())
    numbers = {
        "points": table.height,
        "t_end": args.t_end,
        "eps": [values[EPS][0], values[EPS][-1], args.eps],
        "k_f": [values[KF][0], values[KF][-1], args.kf],
        "sweep_seconds": seconds,
        "core_seconds": core,
        "energy_error_max": float(table["energy_error"].max()),
        "kf_half": dict(zip((f"{e:.4f}" for e in half["eps"]), half["kf_half"].to_list())),
        "kf_star": dict(zip((f"{e:.4f}" for e in kstar["eps"]), kstar["kf_star"].to_list())),
        "transmitted_range": [float(table["transmitted_fraction"].min()), float(table["transmitted_fraction"].max())],
    }
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(grid, half, kstar, seconds, out / f"{NAME}.png")
    print(
        f"{table.height} points in {seconds:.1f} s ({core:.1f} s of stepping in the core); "
        f"transmitted fraction {numbers['transmitted_range'][0]:.2e} ... {numbers['transmitted_range'][1]:.3f}; "
        f"largest energy error {numbers['energy_error_max']:.1e}"
    )
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
