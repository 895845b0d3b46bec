"""Contact dissipation in the reference scene: how the transmitted fraction
and the breather's lifetime change as the restitution coefficient of the
chain's contacts falls from 1.0 (elastic) to 0.8.

    python examples/damped_dimer.py [--out DIR] [--quick]
                                      (default DIR: results/damped_dimer)

Base scene: the built-in reference scene (a 20-granule heavy-first dimer,
eps = 0.5, V0 = 1, striking the centre of the 200 x 200 membrane,
T = rho = 0.1, k_f = 0.001, 128 x 128 mode counts, disk load a = 2,
t_end = 150), and the same scene at eps = 0.6, inside the band of long
breather lifetimes (docs/studies/breather.md).

The chain's contacts are Hunt-Crossley contacts (docs/model.md, Contact
dissipation) whose restitution coefficient e is quoted at the impact speed
V0 = 1 (`chains.0.restitution`, `chains.0.restitution_speed`). The contact
with the membrane is kept elastic (`chains.0.boundary_restitution = 1`; by
default it takes the chain's law), so all the dissipated energy is lost
inside the chain.

1. e = 1.0, 0.975, ..., 0.8 (9 values) at eps = 0.5 and 0.6: transmitted,
   reflected and dissipated fractions of E_in at t_end, and the breather
   lifetime and mean localised energy (docs/metrics.md).
2. eps = 0.6 at e = 1.0, 0.9, 0.8, every step recorded: where the energy
   is in time (chain, membrane, dissipated) and the localised energy
   E_loc(t).

Writes: sweep/ (the e sweeps), e_<e>/ (the three detailed runs),
numbers.json and damped_dimer.png. About 20 s on 2 cores.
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
from matplotlib.lines import Line2D

import granrs
from granrs import plots
from granrs.metrics import localized_energy

#: The study runs on the paper's own discretisation (128 x 128 mode counts,
#: iterative at dt = 0.01; `granrs show paper`), the scene its numbers and
#: figure in docs/studies were measured on.
PAPER = "paper"

NAME = "damped_dimer"
KEY = "chains.0.restitution"
EPS = "chains.0.mass_ratio"
DETAILED = (1.0, 0.9, 0.8)
BREATHER_EPS = 0.6

COLUMNS = (
    EPS,
    KEY,
    "transmitted_fraction",
    "reflected_fraction",
    "e_dissipated_end",
    "e_in",
    "breather_lifetime",
    "breather_mean_fraction",
    "contact_time",
    "energy_error",
)


def base(eps: float) -> granrs.Scene:
    return granrs.Scene.builtin(PAPER).with_values(
        {
            "name": f"{NAME}_{eps:g}",
            EPS: eps,
            KEY: 1.0,
            "chains.0.restitution_speed": 1.0,
            "chains.0.boundary_restitution": 1.0,
        }
    )


def figure(sweep: pl.DataFrame, runs: dict[float, granrs.Result], path: Path) -> None:
    with plots.journal_style():
        _figure(sweep, runs, path)


def _figure(sweep: pl.DataFrame, runs: dict[float, granrs.Result], path: Path) -> None:
    fig = Figure(figsize=(12, 8.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    styles = {0.5: "-", BREATHER_EPS: "--"}

    ax = axes[0, 0]
    for eps, ls in styles.items():
        part = sweep.filter(pl.col(EPS) == eps).sort(KEY)
        e = part[KEY]
        ax.plot(e, part["transmitted_fraction"], "o" + ls, ms=3, color="C0", label=f"transmitted, eps = {eps:g}")
        ax.plot(e, part["reflected_fraction"], "s" + ls, ms=3, color="C1", label=f"reflected, eps = {eps:g}")
        ax.plot(
            e,
            part["e_dissipated_end"] / part["e_in"],
            "^" + ls,
            ms=3,
            color="C3",
            label=f"dissipated, eps = {eps:g}",
        )
    ax.set_xlabel("restitution coefficient e at V0 = 1")
    ax.set_ylabel("fraction of $E_{in}$ at t_end")
    ax.set_xlim(1.005, 0.795)
    ax.set_ylim(0, 1.0)
    ax.legend(loc="upper left", ncol=2)
    ax.set_title("where the energy goes at t_end = 150")

    ax = axes[0, 1]
    for eps, ls in styles.items():
        part = sweep.filter(pl.col(EPS) == eps).sort(KEY)
        ax.plot(
            part[KEY],
            part["breather_lifetime"] / part["contact_time"],
            "o" + ls,
            ms=3,
            color="C2",
            label=f"lifetime, eps = {eps:g}",
        )
    ax.set_xlabel("restitution coefficient e at V0 = 1")
    ax.set_ylabel("breather lifetime / contact time")
    ax.set_xlim(1.005, 0.795)
    low, high = ax.get_ylim()
    ax.set_ylim(0, 1.25 * high)
    ax.legend(loc="upper right")
    ax.set_title("breather lifetime")

    ax = axes[1, 0]
    colours = dict(zip(DETAILED, ("k", "C0", "C3"), strict=True))
    parts = (("chain + interface", "-"), ("membrane", "--"), ("dissipated", ":"))
    for e, res in runs.items():
        en = res.energy
        e_in = res.summary["e_in"]
        chain = en["chain_kinetic"] + en["chain_potential"] + en["interface_potential"]
        # an elastic run keeps no dissipated column: it dissipates nothing
        lost = en["dissipated"] if "dissipated" in en.columns else 0.0 * en["t"]
        for (_, ls), y in zip(parts, (chain, en["boundary"], lost), strict=True):
            ax.plot(en["t"], y / e_in, color=colours[e], lw=1.1, ls=ls)
    # colour: the restitution; line style: where the energy is
    first = ax.legend(
        handles=[Line2D([], [], color=c, lw=1.1, label=f"e = {e:g}") for e, c in colours.items()],
        loc="upper right",
        bbox_to_anchor=(1.0, 0.9),
    )
    ax.add_artist(first)
    ax.legend(
        handles=[Line2D([], [], color="0.3", lw=1.1, ls=ls, label=name) for name, ls in parts],
        loc="upper right",
        bbox_to_anchor=(0.72, 0.9),
    )
    ax.set_xlabel("t (scaled)")
    ax.set_ylabel("fraction of $E_{in}$")
    ax.set_xlim(0, 150)
    ax.set_ylim(0, 1.05)
    ax.set_title(f"eps = {BREATHER_EPS:g}: energy in time")

    ax = axes[1, 1]
    for e, res in runs.items():
        it = res.interface
        s = res.summary
        ax.semilogy(
            it["t"],
            np.maximum(localized_energy(it), 1e-12) / s["e_in"],
            color=colours[e],
            lw=1.0,
            label=f"e = {e:g}: lifetime {s['breather_lifetime']:.1f}",
        )
    ax.set_ylim(1e-4, 3.0)
    ax.set_xlim(0, 100)
    ax.set_xlabel("t (scaled)")
    ax.set_ylabel("$E_{loc}$ / $E_{in}$")
    ax.legend(loc="upper right")
    ax.set_title(f"eps = {BREATHER_EPS:g}: localised energy at the interface")
    fig.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 3 restitution values")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    grid = np.array(DETAILED) if args.quick else np.round(np.linspace(1.0, 0.8, 9), 4)
    sweeps = []
    for eps in (0.5, BREATHER_EPS):
        sc = base(eps).with_values({"output.granules": False})
        sw = granrs.sweep(sc, {KEY: grid}, out=out / "sweep" / f"eps_{eps:g}", progress=sys.stderr.isatty())
        failed = sw.filter(pl.col("error").is_not_null())
        if failed.height:
            raise SystemExit(f"sweep points failed: {failed.select(KEY, 'error').rows()}")
        sweeps.append(sw.with_columns(pl.lit(eps).alias(EPS)).select(COLUMNS))
    sweep = pl.concat(sweeps)
    sweep.write_parquet(out / "sweep.parquet")

    runs: dict[float, granrs.Result] = {}
    for e in DETAILED:
        res = granrs.simulate(base(BREATHER_EPS).with_values({KEY: e, "output.every": 1}), progress=False)
        res.write(out / f"e_{e:g}", overwrite=True)
        runs[e] = res

    numbers: dict[str, Any] = {
        "sweep": {
            f"eps={row[EPS]:g},e={row[KEY]:g}": {
                "transmitted": row["transmitted_fraction"],
                "reflected": row["reflected_fraction"],
                "dissipated": row["e_dissipated_end"] / row["e_in"],
                "lifetime": row["breather_lifetime"],
                "lifetime_contacts": row["breather_lifetime"] / row["contact_time"],
                "mean_localised": row["breather_mean_fraction"],
                "energy_error": row["energy_error"],
            }
            for row in sweep.sort(EPS, KEY).iter_rows(named=True)
        },
        "detailed_eps": BREATHER_EPS,
        "detailed": {
            f"{e:g}": {
                k: r.summary.get(k)
                for k in (
                    "transmitted_fraction",
                    "reflected_fraction",
                    "e_dissipated_end",
                    "e_in",
                    "breather_lifetime",
                    "breather_frequency",
                    "energy_error",
                )
            }
            for e, r in runs.items()
        },
    }
    numbers["wall_seconds"] = time.perf_counter() - started
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(sweep, runs, out / f"{NAME}.png")

    for row in sweep.sort(EPS, KEY, descending=[False, True]).iter_rows(named=True):
        print(
            f"eps {row[EPS]:g}  e {row[KEY]:.3f}: transmitted {row['transmitted_fraction']:.4f}, "
            f"reflected {row['reflected_fraction']:.4f}, dissipated {row['e_dissipated_end'] / row['e_in']:.4f}, "
            f"lifetime {row['breather_lifetime']:.1f} ({row['breather_lifetime'] / row['contact_time']:.1f} t_c), "
            f"energy error {row['energy_error']:.1e}"
        )
    print(f"wrote {out}/ in {numbers['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
