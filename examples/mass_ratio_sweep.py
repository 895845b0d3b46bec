"""Energy transmitted to and reflected from the membrane versus the dimer's
mass ratio eps, next to the dimer's own resonances and anti-resonances.

    python examples/mass_ratio_sweep.py [--out DIR] [--quick] [--literature A,B,...]
                                         (default DIR: results/mass_ratio_sweep)

1. Membrane: the built-in reference scene (a 20-granule heavy-first dimer,
   V0 = 1, striking the centre of the 200 x 200 membrane, T = rho = 0.1,
   k_f = 0.001, 128 x 128 mode counts, disk load a = 2, t_end = 150), swept
   over eps = 0.05 ... 1 in steps of 0.01: transmitted (boundary energy at
   t_end), reflected (chain energy at t_end) and interface fractions of E_in.
2. Chain only: a 100-granule heavy-first dimer with a free far end, struck
   with V0 = 1 (t_end = 190, dt = 0.01, every step recorded). The leading
   pulse's amplitude in unit cell j (granules 2j, 2j+1) is A_j = the larger
   of the cell's two contact forces at the leading pulse's peak
   (the leading pulse at a contact is its first compression episode above
   5% of the largest force in cell 10).
   The attenuation ratio R = A_46 / A_10 compares the pulse near the far end
   with the pulse once it has formed (cells 0-9 are the formation zone of
   the impact). R = 1: the pulse travels undistorted (anti-resonance, a
   local maximum of R); resonances are the local minima. Coarse grid
   eps = 0.05 ... 1 by 0.01, then every interior extremum refined on a grid
   of 0.001 (+-0.012) and located by a parabola through the five points
   around the fine extremum.

Writes: membrane/ (the sweep: summary.parquet),
chain/ (the chain sweeps: summary.parquet with the amplitude profile A_j as
a list column, coarse/ and fine_<k>/ point folders), extrema.parquet,
numbers.json and mass_ratio_sweep.png. About 30 s on 2 cores.

``--literature`` takes published anti-resonance values (comma separated);
the script then prints the difference to the nearest one found here.
"""

from __future__ import annotations

import argparse
import json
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

NAME = "mass_ratio_sweep"
KEY = "chains.0.mass_ratio"
CHAIN_GRANULES = 100
NEAR_CELL = 10  # first cell past the formation zone
FAR_CELL = CHAIN_GRANULES // 2 - 4  # 46: four cells before the free end
#: The leading pulse at a contact: its first compression above this
#: fraction of the largest force in cell NEAR_CELL.
LEADING_THRESHOLD = 0.05
#: Extrema of the coarse R smaller than this (in R) are not refined.
PROMINENCE = 5e-4


def membrane_scene() -> granrs.Scene:
    return granrs.Scene.builtin(PAPER).with_values({"name": "mass_ratio_membrane", "output.granules": False})


def chain_scene() -> granrs.Scene:
    n = CHAIN_GRANULES
    return granrs.Scene.from_dict(
        {
            "units": "scaled",
            "t_end": 1.6 * n + 30.0,
            "name": "dimer_free_end",
            "boundary": {"kind": "free"},
            "chains": [
                {
                    "kind": "dimer",
                    "granules": n,
                    "mass_ratio": 0.5,
                    "first": "heavy",
                    "heavy_mass": 1.0,
                    "stiffness": 1.0,
                    "velocity": 1.0,
                }
            ],
            "solver": {"method": "iterative", "dt": 0.01},
            "output": {"every": 1, "energy": False, "interface": False, "granules": True},
        }
    )


def pulse_amplitudes(result: granrs.Result) -> dict[str, Any]:
    """The measure of a chain point (run where the point ran): the leading
    pulse's amplitude per unit cell and the attenuation ratio R.

    The leading pulse at a contact is its first compression episode above
    a threshold (5% of the largest force in cell NEAR_CELL); its amplitude
    is the largest force in that episode. (The largest force over the whole
    run would, near the resonance, switch to a trailing pulse.)"""
    n = CHAIN_GRANULES
    granules = result.granules.sort("t", "granule")
    force = granules["force"].to_numpy().reshape(-1, n)[:, : n - 1]  # rows: time, columns: contact
    threshold = LEADING_THRESHOLD * force[:, 2 * NEAR_CELL : 2 * NEAR_CELL + 2].max()
    leading = np.zeros(n - 1)
    for contact in range(n - 1):
        above = force[:, contact] > threshold
        if not above.any():
            continue
        start = int(np.argmax(above))
        ends = np.flatnonzero(~above[start:])
        stop = start + int(ends[0]) if ends.size else force.shape[0]
        leading[contact] = force[start:stop, contact].max()
    cells = np.maximum(leading[0 : n - 2 : 2], leading[1 : n - 1 : 2])
    return {"amplitude": cells.tolist(), "attenuation_ratio": float(cells[FAR_CELL] / cells[NEAR_CELL])}


def local_extrema(eps: np.ndarray, r: np.ndarray) -> list[tuple[str, int]]:
    """Interior local maxima ("anti-resonance") and minima ("resonance") of
    r, each at least PROMINENCE above / below both neighbours' extremes."""
    found: list[tuple[str, int]] = []
    for i in range(1, len(r) - 1):
        lo, hi = max(0, i - 2), min(len(r), i + 3)
        window = np.delete(r[lo:hi], i - lo)
        if r[i] > r[i - 1] and r[i] >= r[i + 1] and r[i] - window.min() > PROMINENCE:
            found.append(("anti-resonance", i))
        elif r[i] < r[i - 1] and r[i] <= r[i + 1] and window.max() - r[i] > PROMINENCE:
            found.append(("resonance", i))
    return found


def parabola_vertex(x: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex of the least-squares parabola through the (up to) five points
    around index i; the sample itself if the fit is not curved."""
    lo, hi = max(0, i - 2), min(len(x), i + 3)
    a, b, c = np.polyfit(x[lo:hi], y[lo:hi], 2)
    if a == 0.0:
        return float(x[i]), float(y[i])
    xv = float(np.clip(-b / (2 * a), x[lo], x[hi - 1]))
    return xv, float(np.polyval([a, b, c], xv))


def figure(membrane: pl.DataFrame, coarse: pl.DataFrame, fine: pl.DataFrame, extrema: pl.DataFrame, path: Path) -> None:
    with plots.journal_style():
        _figure(membrane, coarse, fine, extrema, path)


def _figure(
    membrane: pl.DataFrame, coarse: pl.DataFrame, fine: pl.DataFrame, extrema: pl.DataFrame, path: Path
) -> None:
    fig = Figure(figsize=(11, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, sharex=True)
    m = membrane.filter(pl.col("error").is_null()).sort(KEY)
    ax1.plot(m[KEY], m["transmitted_fraction"], "o-", ms=2.5, label="transmitted (membrane at $t_{end}$)")
    ax1.plot(m[KEY], m["reflected_fraction"], "s-", ms=2.5, label="reflected (chain at $t_{end}$)")
    ax1.plot(m[KEY], m["interface_fraction"], ":", color="0.5", label="interface potential at $t_{end}$")
    ax1.set_xlabel(r"mass ratio $\varepsilon = m_L/m_H$")
    ax1.set_ylabel("fraction of $E_{in}$")
    ax1.set_title("20-granule dimer on the membrane (reference scene)")
    ax1.set_ylim(0, 1)
    c = coarse.sort(KEY)
    ax2.plot(c[KEY], c["attenuation_ratio"], "-", color="C2", lw=1.2, label="R, coarse grid (step 0.01)")
    if fine.height:
        f = fine.sort(KEY)
        ax2.plot(f[KEY], f["attenuation_ratio"], ".", color="C2", ms=3, label="R, refined grid (step 0.001)")
    for kind, marker, color in (("anti-resonance", "^", "C3"), ("resonance", "v", "C0")):
        rows = extrema.filter(pl.col("kind") == kind)
        ax2.plot(rows["eps"], rows["ratio"], marker, color=color, ms=7, label=f"chain's {kind}s", ls="none")
        for i, e in enumerate(rows["eps"]):
            for ax in (ax1, ax2):
                # one legend entry per kind for the dashed lines of both panels
                name = f"eps of a chain {kind} (dashed)" if i == 0 and ax is ax1 else None
                ax.axvline(e, color=color, lw=0.6, ls="--", alpha=0.6, label=name)
    ax2.set_xlabel(r"mass ratio $\varepsilon$")
    ax2.set_ylabel(f"$R = A_{{{FAR_CELL}}} / A_{{{NEAR_CELL}}}$ (leading-pulse force ratio)")
    ax2.set_title(f"{CHAIN_GRANULES}-granule dimer, free end: pulse attenuation")
    # below the panels, where they cover no data
    handles = ax1.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="outside lower center", ncol=3)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--quick", action="store_true", help="a coarse smoke run (11 + 11 points, no refinement)")
    parser.add_argument("--literature", default="", help="published anti-resonance eps values, comma separated")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    progress = sys.stderr.isatty()

    step = 0.095 if args.quick else 0.01
    eps = np.round(np.arange(0.05, 1.0 + 1e-9, step), 4)

    print(f"1/3 membrane: {eps.size} mass ratios on the reference scene", flush=True)
    membrane = granrs.sweep(membrane_scene(), {KEY: eps}, out=out / "membrane", progress=progress)

    print(f"2/3 chain only: {eps.size} mass ratios, {CHAIN_GRANULES} granules, free end", flush=True)
    chain = chain_scene()
    coarse = granrs.sweep(
        chain, {KEY: eps}, out=out / "chain" / "coarse", progress=progress, measure=pulse_amplitudes, tables=[]
    )
    ok = coarse.filter(pl.col("error").is_null()).sort(KEY)
    x, r = ok[KEY].to_numpy(), ok["attenuation_ratio"].to_numpy()

    rows: list[dict[str, Any]] = []
    fine_tables: list[pl.DataFrame] = []
    found = local_extrema(x, r)
    print(f"3/3 refining {len(found)} extrema of R on a 0.001 grid", flush=True)
    for k, (kind, i) in enumerate(found):
        if args.quick:
            xv, rv = parabola_vertex(x, r, i)
        else:
            grid = np.round(np.arange(x[i] - 0.012, x[i] + 0.012 + 1e-9, 0.001), 4)
            grid = grid[(grid > 0) & (grid <= 1.0)]
            fine = granrs.sweep(
                chain,
                {KEY: grid},
                out=out / "chain" / f"fine_{k}",
                progress=progress,
                measure=pulse_amplitudes,
                tables=[],
            )
            fine = fine.filter(pl.col("error").is_null()).sort(KEY)
            fine_tables.append(fine.with_columns(pl.lit(k).alias("refinement")))
            fx, fr = fine[KEY].to_numpy(), fine["attenuation_ratio"].to_numpy()
            j = int(np.argmax(fr) if kind == "anti-resonance" else np.argmin(fr))
            xv, rv = parabola_vertex(fx, fr, j)
        rows.append({"kind": kind, "eps": round(xv, 4), "ratio": rv, "coarse_eps": float(x[i])})
    extrema = pl.DataFrame(
        rows, schema={"kind": pl.Utf8, "eps": pl.Float64, "ratio": pl.Float64, "coarse_eps": pl.Float64}
    )
    extrema = extrema.sort("eps", descending=True)
    extrema.write_parquet(out / "extrema.parquet")
    fine_all = pl.concat(fine_tables, how="diagonal_relaxed") if fine_tables else ok.head(0)
    pl.concat([ok.with_columns(pl.lit(-1).alias("refinement")), fine_all], how="diagonal_relaxed").drop(
        "amplitude"
    ).write_parquet(out / "chain" / "summary.parquet")

    # the membrane's response at the chain's extrema
    m = membrane.filter(pl.col("error").is_null()).sort(KEY)
    mx, mt = m[KEY].to_numpy(), m["transmitted_fraction"].to_numpy()
    at = [
        {**row, "transmitted_fraction": float(np.interp(row["eps"], mx, mt))} for row in extrema.iter_rows(named=True)
    ]
    imin, imax = int(np.argmin(mt)), int(np.argmax(mt))
    # the membrane's own extrema of the transmitted fraction (local maxima
    # "high", minima "low"), located like those of R on the coarse grid
    membrane_extrema = [
        {"kind": "high" if kind == "anti-resonance" else "low", "eps": round(v[0], 4), "transmitted_fraction": v[1]}
        for kind, i in local_extrema(mx, mt)
        for v in [parabola_vertex(mx, mt, i)]
    ]
    literature = [float(v) for v in args.literature.split(",") if v.strip()]
    numbers = {
        "membrane": {
            "points": int(m.height),
            "transmitted_min": {"eps": float(mx[imin]), "fraction": float(mt[imin])},
            "transmitted_max": {"eps": float(mx[imax]), "fraction": float(mt[imax])},
            "energy_error_max": float(m["energy_error"].max()),
            "extrema": membrane_extrema,
        },
        "chain": {
            "granules": CHAIN_GRANULES,
            "near_cell": NEAR_CELL,
            "far_cell": FAR_CELL,
            "energy_error_max": float(ok["energy_error"].max()),
            "extrema": at,
        },
        "literature_anti_resonances": literature,
        "wall_seconds": time.perf_counter() - started,
    }
    if literature:
        anti = [row["eps"] for row in at if row["kind"] == "anti-resonance"]
        numbers["literature_difference"] = [
            {
                "published": p,
                "found": min(anti, key=lambda e: abs(e - p)),
                "difference": min(anti, key=lambda e: abs(e - p)) - p,
            }
            for p in literature
            if anti
        ]
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(membrane, ok, fine_all, extrema, out / f"{NAME}.png")

    print(
        f"membrane: transmitted fraction from {mt[imin]:.3f} (eps = {mx[imin]:.2f}) to {mt[imax]:.3f} (eps = {mx[imax]:.2f})"
    )
    print("membrane: local extrema of the transmitted fraction:")
    for row in membrane_extrema:
        print(f"  {row['kind']:<4} eps = {row['eps']:.3f}  T = {row['transmitted_fraction']:.3f}")
    print("chain-only extrema of R (eps, R, transmitted fraction on the membrane there):")
    for row in at:
        print(
            f"  {row['kind']:<15} eps = {row['eps']:.4f}  R = {row['ratio']:.4f}  T = {row['transmitted_fraction']:.3f}"
        )
    for d in numbers.get("literature_difference", []):
        print(f"  published {d['published']:.4f} -> found {d['found']:.4f} (difference {d['difference']:+.4f})")
    print(f"wrote {out}/ in {numbers['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
