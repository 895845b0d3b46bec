"""Two chains on one membrane: the energy an unexcited chain receives, and
when the boundary wave reaches it, versus the distance between the contact
points.

    python examples/two_chains.py [--out DIR]      (default results/two_chains)

Base scene: the built-in ``paper`` scene (a 20-granule dimer, eps = 0.5,
V0 = 1, at the centre of the 200 x 200 membrane, c = 1, 128 x 128 mode
counts, t_end = 150) plus a second, identical dimer at rest at
(100 + d, 100). A granrs.sweep over ``chains.1.at`` (d = 10 ... 90) and
``boundary.foundation`` (the reference k_f = 0.001, and 0 for comparison):
18 runs in parallel on all cores (~9 s on 2 idle cores).

Writes: sweep/ (each point's tables and the sweep's summary.parquet),
arrivals.parquet and received.parquet (one row per point),
numbers.json and two_chains.png.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import granrs

try:
    from granrs import chains, plots, spectra
except ImportError:  # an installed package that predates these modules
    granrs.__path__.append(str(Path(__file__).resolve().parents[1] / "python" / "granrs"))
    from granrs import chains, plots, spectra

NAME = "two_chains"
DISTANCES = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0)
FOUNDATIONS = (0.001, 0.0)  # the reference k_f, and none
THRESHOLD = chains.ARRIVAL_THRESHOLD
TRACE_DISTANCES = (20.0, 50.0, 80.0)


def base_scene() -> granrs.Scene:
    # the paper's discretisation, whatever the reference scene's preset becomes
    data = granrs.Scene.builtin("paper").to_dict()
    data["name"] = NAME
    receiver = copy.deepcopy(data["chains"][0])
    receiver["velocity"] = 0.0
    receiver["at"] = [100.0 + DISTANCES[0], 100.0]
    data["chains"].append(receiver)
    data["output"]["granules"] = False
    return granrs.Scene.from_dict(data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    scene = base_scene()
    c = spectra.wave_speed(scene)
    table = granrs.sweep(
        scene,
        {"boundary.foundation": list(FOUNDATIONS), "chains.1.at": [[100.0 + d, 100.0] for d in DISTANCES]},
        out=out / "sweep",
        progress=True,
        tables=True,
    )
    failed = table.filter(pl.col("error").is_not_null())
    if failed.height:
        print(failed.select("point", "error"), file=sys.stderr)
        return 1

    arrivals, received, traces = [], [], {}
    points = granrs.load(out / "sweep")
    for row in table.iter_rows(named=True):
        res = points[row["point"]]
        kf = row["boundary.foundation"]
        arr = chains.arrival_times(res, threshold=THRESHOLD).filter(pl.col("chain") == 1)
        rec = chains.energy_received(res)
        arrivals.append(arr.with_columns(pl.lit(kf).alias("foundation"), pl.lit(row["point"]).alias("point")))
        received.append(rec.with_columns(pl.lit(kf).alias("foundation"), pl.lit(row["point"]).alias("point")))
        d = float(arr["distance"][0])
        if any(abs(d - td) < 1e-9 for td in TRACE_DISTANCES):
            iface = res.interface.filter(pl.col("chain") == 1).sort("t")
            t_e, e_1 = chains.chain_energy(res, 1)
            traces[(kf, d)] = {
                "t": iface["t"].to_numpy(),
                "w": iface["w_contact"].to_numpy(),
                "t_e": t_e,
                "e": e_1 / res.summary["e_in"],
                "t_onset": float(arr["t_onset"][0]),
            }
    arrivals_df = pl.concat(arrivals).sort("foundation", "distance")
    received_df = pl.concat(received).sort("foundation", "distance")
    arrivals_df.write_parquet(out / "arrivals.parquet")
    received_df.write_parquet(out / "received.parquet")

    numbers: dict[str, object] = {"wave_speed_c": c, "threshold": THRESHOLD, "distances": list(DISTANCES)}
    for kf in FOUNDATIONS:
        a = arrivals_df.filter(pl.col("foundation") == kf)
        r = received_df.filter(pl.col("foundation") == kf)
        slope, offset = np.polyfit(a["d_over_c"].to_numpy(), a["delay"].to_numpy(), 1)
        tag = f"kf_{kf:g}"
        numbers[tag] = {
            "t_onset": float(a["t_onset"][0]),
            "delay": a["delay"].to_list(),
            "delay_over_d_over_c": a["ratio"].to_list(),
            "delay_w": a["delay_w"].to_list(),
            "fit_delay_vs_d_over_c_slope": float(slope),
            "fit_offset": float(offset),
            "apparent_speed": float(1.0 / slope),
            "receiver_w_min": a["w_min"].to_list(),
            "receiver_w_max": a["w_max"].to_list(),
            "received_max_fraction": r["max_fraction"].to_list(),
            "received_t_max": r["t_max"].to_list(),
            "received_final_fraction": r["final_fraction"].to_list(),
            "received_final_chain_fraction": r["final_chain_fraction"].to_list(),
        }

    # -- figure ---------------------------------------------------------------
    with plots.journal_style():
        fig = Figure(figsize=(11.0, 9.0), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2)
        styles = {FOUNDATIONS[0]: ("C0", "o", "k_f = 0.001 (reference)"), FOUNDATIONS[1]: ("C1", "s", "k_f = 0")}

        ax = axes[0, 0]
        for kf in FOUNDATIONS:
            a = arrivals_df.filter(pl.col("foundation") == kf)
            col, mk, lab = styles[kf]
            ax.plot(a["d_over_c"], a["delay"], mk, color=col, mfc="none", label=lab)
        dd = np.array([0.0, max(DISTANCES) / c])
        ax.plot(dd, dd, "k--", lw=0.8, label="delay = d / c")
        ax.set_xlabel("d / c (scaled time)")
        ax.set_ylabel(f"arrival - contact onset (scaled time;\narrival: {THRESHOLD:g} of max |w_c|)")
        ax.set_title("arrival at the unexcited chain")
        ax.legend(loc="upper left")

        ax = axes[0, 1]
        # every value as it is, down to the k_f = 0 receivers' ~1e-14; a value
        # a log axis cannot show (<= 0) is drawn at the floor and said so
        positive = [
            v
            for column in ("max_fraction", "final_fraction")
            for v in received_df[column].to_list()
            if v is not None and v > 0
        ]
        floor = 10.0 ** np.floor(np.log10(min(positive))) / 3.0 if positive else 1e-16
        clipped = 0
        for kf in FOUNDATIONS:
            r = received_df.filter(pl.col("foundation") == kf)
            col, mk, lab = styles[kf]
            for column, line, fill, what in (
                ("max_fraction", "-", None, "max"),
                ("final_fraction", ":", "none", "at t_end"),
            ):
                values = r[column].fill_null(0.0).to_numpy()
                clipped += int((values <= 0).sum())
                ax.semilogy(
                    r["distance"],
                    np.where(values > 0, values, floor),
                    mk + line,
                    color=col,
                    mfc=fill,
                    label=f"{what}, {lab}",
                )
        ax.set_ylim(bottom=floor / 2)
        if clipped:
            ax.axhline(floor, color="0.5", lw=0.6, ls="--")
            ax.text(0.02, 0.02, f"{clipped} values <= 0 drawn at {floor:.0e}", transform=ax.transAxes, fontsize=9)
        ax.set_xlabel("distance d between contact points (scaled)")
        ax.set_ylabel("energy of the unexcited chain / $E_{in}$")
        ax.set_title("energy received (t_end = 150)")
        # below the panel: inside it would cover the k_f = 0 curves
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)

        ax = axes[1, 0]
        for k, d in enumerate(TRACE_DISTANCES):
            tr = traces.get((FOUNDATIONS[0], d))
            if tr is None:
                continue
            ax.plot(tr["t"] - tr["t_onset"], tr["w"], color=f"C{k}", label=f"d = {d:g}")
            ax.axvline(d / c, color=f"C{k}", ls=":", lw=0.8)
            tr0 = traces.get((FOUNDATIONS[1], d))
            if tr0 is not None:
                ax.plot(tr0["t"] - tr0["t_onset"], tr0["w"], color=f"C{k}", lw=0.7, ls="--")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.plot([], [], color="0.3", label="k_f = 0.001")
        ax.plot([], [], color="0.3", lw=0.7, ls="--", label="k_f = 0")
        ax.plot([], [], color="0.3", lw=0.8, ls=":", label="t = d / c")
        ax.set_xlabel("t - contact onset of the excited chain (scaled)")
        ax.set_ylabel("w at the unexcited chain's contact (scaled)")
        ax.set_title("membrane displacement under the unexcited chain")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)

        ax = axes[1, 1]
        for k, d in enumerate(TRACE_DISTANCES):
            tr = traces.get((FOUNDATIONS[0], d))
            if tr is None:
                continue
            ax.plot(tr["t_e"], tr["e"], color=f"C{k}", label=f"d = {d:g}")
        ax.set_xlabel("t (scaled)")
        ax.set_ylabel("$E_1 / E_{in}$ (k_f = 0.001)")
        ax.set_title("energy of the unexcited chain in time")
        ax.legend(loc="upper left")
        fig.suptitle(
            "reference dimer at the centre, an identical chain at rest at distance d (membrane 200 x 200, c = 1)",
        )
        fig.savefig(out / f"{NAME}.png", dpi=90)

    numbers["script_seconds"] = time.perf_counter() - started
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    with pl.Config(tbl_cols=20, tbl_width_chars=200, tbl_rows=40):
        print(
            arrivals_df.select(
                "foundation",
                "distance",
                "d_over_c",
                "t_onset",
                "t_arrival",
                "delay",
                "ratio",
                "delay_w",
                "w_min",
                "w_max",
            )
        )
        print(
            received_df.select(
                "foundation", "distance", "max_fraction", "t_max", "final_fraction", "final_chain_fraction"
            )
        )
    for kf in FOUNDATIONS:
        n = numbers[f"kf_{kf:g}"]
        print(f"k_f = {kf:g}: delay = {n['fit_delay_vs_d_over_c_slope']:.4f} d/c + {n['fit_offset']:.3f}")
    print(f"wrote {out}/ in {numbers['script_seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
