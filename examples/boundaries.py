"""The same dimer on five boundaries - rigid wall, free end, string,
membrane, plate - and where its energy goes.

    python examples/boundaries.py [--out DIR] [--eps 0.5]
                                   (default DIR: results/boundaries)

The chain is the built-in ``paper`` scene's (20 granules, heavy first, eps = 0.5,
m_H = 1, k = k_b = 1, V0 = 1, t_end = 150, dt = 0.01), striking the centre
of each boundary:

- wall: rigid; free: no boundary contact (the pulse reflects from the free
  end as the chain flies apart);
- membrane: the reference membrane, 200 x 200, T = 0.1, rho = 0.1,
  k_f = 0.001 (wave speed c = sqrt(T/rho) = 1, cut-off frequency
  sqrt(k_f/rho) = 0.1), 128 x 128 mode counts, disk load of radius a = 2;
- string: the strip of that membrane as wide as the contact disk,
  w = 2a = 4: length 200, tension T w = 0.4, line density rho w = 0.4,
  foundation k_f w = 0.004, so the same c = 1 and cut-off 0.1; its point
  impedance is Z = 2 sqrt(T_s rho_s) = 0.8 (force per velocity, frequency
  independent); 4096 mode counts (point load);
- plate: simply supported Kirchhoff plate, 200 x 200, rho h = 0.1 and
  k_f = 0.001 as the membrane (the same cut-off 0.1), bending stiffness
  D = 0.1 chosen so that its point impedance Z = 8 sqrt(D rho h) = 0.8
  equals the string's; at the impact frequency pi / t_c ~ 1.7 its flexural
  waves run at (D / rho h)^(1/4) sqrt(omega) ~ 1.3, close to the membrane's
  c = 1; 128 x 128 mode counts, disk load a = 2.

Mode counts are converged: string 1024 -> 4096 modes changes the transmitted
fraction by 0.3%, plate 128 -> 256 by < 0.01%, membrane 128 -> 256 by 0.3%.

Writes: sweep/ (each boundary's energy table and summary.parquet),
partition.parquet (one row per boundary), numbers.json and boundaries.png.
About 5 s on 2 cores.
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
from granrs.sweep import sweep_tables

NAME = "boundaries"
PATCH = 2.0
#: A fraction of E_in below this is less than a pixel high in the bar chart.
VISIBLE_FRACTION = 2e-3
BOUNDARIES: dict[str, dict[str, Any]] = {
    "wall": {"kind": "wall"},
    "free": {"kind": "free"},
    "string": {
        "kind": "string",
        "size": [200.0],
        "tension": 0.1 * 2 * PATCH,
        "density": 0.1 * 2 * PATCH,
        "foundation": 0.001 * 2 * PATCH,
        "modes": [4096],
    },
    "membrane": {
        "kind": "membrane",
        "size": [200.0, 200.0],
        "tension": 0.1,
        "density": 0.1,
        "foundation": 0.001,
        "modes": [128, 128],
        "load": "disk",
        "patch_radius": PATCH,
    },
    "plate": {
        "kind": "plate",
        "size": [200.0, 200.0],
        "bending_stiffness": 0.1,
        "density": 0.1,
        "foundation": 0.001,
        "modes": [128, 128],
        "load": "disk",
        "patch_radius": PATCH,
    },
}

SHOWN = (
    "transmitted_fraction",
    "reflected_fraction",
    "interface_fraction",
    "breather_lifetime",
    "breather_mean_fraction",
    "breather_frequency",
    "energy_error",
    "flux_error",
    "modes",
)


def base_scene(eps: float) -> granrs.Scene:
    # the paper's discretisation, whatever the reference scene's preset becomes
    data = granrs.Scene.builtin("paper").to_dict(defaults=False)
    data["name"] = NAME
    data["chains"][0]["mass_ratio"] = eps
    # the centre of whichever boundary; the boundary contact's stiffness is
    # the chain's (a free end takes neither), and so is the interface table
    data["chains"][0].pop("at", None)
    data["chains"][0].pop("boundary_stiffness", None)
    data["output"].pop("interface", None)
    data["output"]["granules"] = False
    return granrs.Scene.from_dict(data)


def point_impedances() -> dict[str, float]:
    s, p = BOUNDARIES["string"], BOUNDARIES["plate"]
    return {
        "string": 2.0 * float(np.sqrt(s["tension"] * s["density"])),
        "plate": 8.0 * float(np.sqrt(p["bending_stiffness"] * p["density"])),
    }


def figure(partition: pl.DataFrame, energy: pl.DataFrame, eps: float, path: Path) -> None:
    with plots.journal_style():
        _figure(partition, energy, eps, path)


def _figure(partition: pl.DataFrame, energy: pl.DataFrame, eps: float, path: Path) -> None:
    fig = Figure(figsize=(12, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 1.3])
    ax1 = fig.add_subplot(grid[:, 0])
    ax2 = fig.add_subplot(grid[0, 1])
    ax3 = fig.add_subplot(grid[1, 1], sharex=ax2)
    labels = partition["label"].to_list()
    x = np.arange(len(labels))
    bottom = np.zeros(len(labels))
    hidden = []
    for column, name, color in (
        ("transmitted_fraction", "transmitted (boundary)", "C0"),
        ("reflected_fraction", "reflected (chain)", "C1"),
        ("interface_fraction", "interface potential", "C2"),
    ):
        values = partition[column].fill_null(0.0).to_numpy()
        largest = float(np.abs(values).max(initial=0.0))
        if largest < VISIBLE_FRACTION:
            # thinner than a line at this scale: said in words, not as a
            # legend entry of a bar nobody can see
            hidden.append(f"{name}, {'0' if largest == 0 else f'at most {largest:.1e}'} on every boundary")
            continue
        ax1.bar(x, values, bottom=bottom, color=color, label=name, width=0.6)
        bottom += values
    # the transmitted fraction of each boundary, above its bar
    for i, row in enumerate(partition.iter_rows(named=True)):
        ax1.text(i, 1.02, f"{row['transmitted_fraction']:.3f}", ha="center", fontsize=9)
    ax1.set_xticks(x, labels)
    ax1.set_ylim(0, 1.1)
    ax1.set_ylabel("fraction of $E_{in}$ at $t_{end}$")
    ax1.set_title(f"energy partition (transmitted fraction above each bar)\n20-granule dimer, eps = {eps:g}")
    # below the bars, so that it hides none of them
    ax1.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.07),
        ncol=2,
        frameon=False,
        title=f"not drawn: {'; '.join(hidden)}" if hidden else None,
    )

    # wall and free end have no boundary energy: one line at 0 stands for
    # both; in the chain panel the free end's constant 1 is drawn dotted so
    # that the wall's rebound stays visible over it
    colors = dict(zip(BOUNDARIES, ("k", "0.55", "C2", "C3", "C4")))
    styles = {"free": {"ls": ":", "lw": 2.0}}
    for label in labels:
        rows = energy.filter(pl.col("label") == label).sort("t")
        e_in = float(rows["total"][0])
        chain = (rows["chain_kinetic"] + rows["chain_potential"]) / e_in
        style = {"color": colors[label], "lw": 1.4, **styles.get(label, {})}
        if label == "wall":
            ax2.plot(rows["t"], rows["boundary"] / e_in, color="k", lw=1.4, label="wall, free (no boundary energy)")
        elif label != "free":
            ax2.plot(rows["t"], rows["boundary"] / e_in, label=label, **style)
        ax3.plot(rows["t"], chain, label=label, **style)
    ax2.set_ylabel("boundary energy / $E_{in}$")
    ax2.set_title("boundary energy in time")
    ax2.tick_params(labelbottom=False)
    ax3.set_xlabel("t (scaled)")
    ax3.set_ylabel("chain energy / $E_{in}$")
    ax3.set_title("chain energy (kinetic + inter-granule potential) in time")
    for ax in (ax2, ax3):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--eps", type=float, default=0.5, help="mass ratio of the dimer (default 0.5)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    labels = list(BOUNDARIES)
    table = granrs.sweep(
        base_scene(args.eps),
        {"boundary": [BOUNDARIES[k] for k in labels]},
        out=out / "sweep",
        progress=sys.stderr.isatty(),
        tables=["energy"],
    )
    table = table.with_columns(pl.Series("label", [labels[i] for i in table["point"]]))
    failed = table.filter(pl.col("error").is_not_null())
    if failed.height:
        print(f"failed: {failed.select('label', 'error').rows()}", file=sys.stderr)
    partition = table.select("point", "label", *[c for c in SHOWN if c in table.columns], "error").sort("point")
    partition.write_parquet(out / "partition.parquet")
    energy = sweep_tables(out / "sweep", "energy").with_columns(
        pl.col("point").map_elements(lambda p: labels[p], return_dtype=pl.Utf8).alias("label")
    )
    numbers = {
        "eps": args.eps,
        "boundaries": {row["label"]: {k: row.get(k) for k in SHOWN} for row in partition.iter_rows(named=True)},
        "parameters": BOUNDARIES,
        "point_impedance": point_impedances(),
        "wall_seconds": time.perf_counter() - started,
    }
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(partition.filter(pl.col("error").is_null()), energy, args.eps, out / f"{NAME}.png")

    with pl.Config(tbl_rows=10, tbl_cols=-1, tbl_width_chars=160, fmt_float="mixed", tbl_hide_dataframe_shape=True):
        print(partition.drop("point", "error"))
    print(f"wrote {out}/ in {numbers['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
