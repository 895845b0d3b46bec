"""A transient breather at the chain-membrane interface: energy localised
in the last granules in time, and the spectrogram of their motion.

    python examples/breather.py [--out DIR] [--eps 0.6] [--quick]
                                 (default DIR: results/breather)

Base scene: the built-in reference scene (a 20-granule heavy-first dimer,
V0 = 1, striking the centre of the 200 x 200 membrane, T = rho = 0.1,
k_f = 0.001, 128 x 128 mode counts, disk load a = 2, t_end = 150).

1. The breather metrics (docs/metrics.md; n_b = 4) over eps = 0.05 ... 1
   (step 0.025): which mass ratios trap energy at the interface.
2. The case ``--eps`` (default 0.6, inside the band of long lifetimes),
   every step recorded (dt = 0.01): the breather energy E_b(t) and the
   localised energy E_loc(t) with the end of the primary pulse and the
   lifetime marked, next to the homogeneous chain (eps = 1) on a rigid wall,
   which rebounds without localisation; the energy of each of the last ten
   granules (kinetic + half of each adjacent contact's potential) in time;
   and the spectrogram of the last two granules' velocities (Hann windows
   of 12 time units, hop 0.5), with the breather frequency marked.

Writes: sweep/ (the eps sweep), breather_<eps>/ and rebound_wall/ (the two
runs' tables), granule_energy.parquet (last ten granules, long format),
spectrogram.parquet, numbers.json and breather.png. About 15 s on 2 cores.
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
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

import granrs
from granrs import plots
from granrs.metrics import localized_energy

#: The study runs on the paper's own discretisation (128 x 128 mode counts,
#: iterative at dt = 0.01; `granrs show paper`), the scene its numbers and
#: figure in docs/studies were measured on.
PAPER = "paper"

NAME = "breather"
KEY = "chains.0.mass_ratio"
LAST = 10  # granules shown in the localisation map
WINDOW = 12.0  # spectrogram window (time units)
HOP = 0.5

METRICS = (
    "breather_peak_fraction",
    "breather_t_primary",
    "breather_peak_after_fraction",
    "breather_mean_fraction",
    "breather_mean_alive_fraction",
    "breather_lifetime",
    "breather_censored",
    "breather_frequency",
    "contact_time",
    "transmitted_fraction",
    "reflected_fraction",
    "energy_error",
)


def scene(eps: float, boundary: str = "membrane", every: int = 10) -> granrs.Scene:
    values: dict[str, Any] = {"name": f"{NAME}_{boundary}_{eps:g}", KEY: eps, "output.every": every}
    scene = granrs.Scene.builtin(PAPER)
    if boundary != "membrane":
        scene = scene.on_boundary({"kind": boundary})
    return scene.with_values(values)


def granule_energy(result: granrs.Result) -> pl.DataFrame:
    """Energy of each of the last LAST granules in time: kinetic energy plus
    half the Hertz potential of each contact it takes part in (the boundary
    contact counts whole for the last granule)."""
    sc = result.scene
    assert sc is not None
    n = int(sc.get("chains.0.granules"))
    eps = float(sc.get(KEY))
    heavy = float(sc.get("chains.0.heavy_mass", 1.0))
    k = float(sc.get("chains.0.stiffness"))
    kb = float(sc.get("chains.0.boundary_stiffness"))
    first_light = sc.get("chains.0.first", "heavy") == "light"
    g = result.granules.filter(pl.col("granule") >= n - LAST - 1).sort("t", "granule")
    mass = pl.when(((pl.col("granule") % 2) == 1) ^ first_light).then(eps * heavy).otherwise(heavy)
    stiff = pl.when(pl.col("granule") == n - 1).then(kb).otherwise(k)
    # potential of the contact between this granule and the next (towards the boundary)
    g = g.with_columns(
        (0.5 * mass * pl.col("v") ** 2).alias("kinetic"),
        (0.4 * pl.col("force").clip(0.0) ** (5.0 / 3.0) / stiff ** (2.0 / 3.0)).alias("contact"),
    )
    g = g.with_columns(pl.col("contact").shift(1).over("t").fill_null(0.0).alias("contact_before"))
    share = pl.when(pl.col("granule") == n - 1).then(pl.col("contact")).otherwise(0.5 * pl.col("contact"))
    return g.filter(pl.col("granule") >= n - LAST).select(
        "t",
        "granule",
        (pl.col("kinetic") + share + 0.5 * pl.col("contact_before")).alias("energy"),
    )


def spectrogram(
    t: np.ndarray, x: np.ndarray, window: float = WINDOW, hop: float = HOP
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|STFT|^2 of x(t) on a uniform grid: Hann windows of ``window`` time
    units every ``hop``; returns (window centres, frequencies in cycles per
    time unit, power[centre, frequency])."""
    h = float(np.median(np.diff(t)))
    m = int(round(window / h))
    step = max(1, int(round(hop / h)))
    taper = np.hanning(m)
    starts = np.arange(0, x.size - m + 1, step)
    frames = np.stack([(x[s : s + m] - x[s : s + m].mean()) * taper for s in starts])
    power = np.abs(np.fft.rfft(frames, axis=1)) ** 2
    return t[starts + m // 2], np.fft.rfftfreq(m, h), power


def figure(
    sweep: pl.DataFrame,
    res: granrs.Result,
    wall: granrs.Result,
    energy_map: pl.DataFrame,
    spec: tuple[np.ndarray, np.ndarray, np.ndarray],
    eps: float,
    path: Path,
) -> None:
    with plots.journal_style():
        _figure(sweep, res, wall, energy_map, spec, eps, path)


def _figure(
    sweep: pl.DataFrame,
    res: granrs.Result,
    wall: granrs.Result,
    energy_map: pl.DataFrame,
    spec: tuple[np.ndarray, np.ndarray, np.ndarray],
    eps: float,
    path: Path,
) -> None:
    s, sw = res.summary, wall.summary
    e_in = s["e_in"]
    fig = Figure(figsize=(12, 8.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)

    ax = axes[0, 0]
    ok = sweep.filter(pl.col("error").is_null()).sort(KEY)
    ax.plot(ok[KEY], ok["breather_lifetime"] / ok["contact_time"], "o-", ms=3, label="lifetime / contact time")
    ax.set_xlabel(r"mass ratio $\varepsilon$")
    ax.set_ylabel("breather lifetime / contact time")
    ax2 = ax.twinx()
    ax2.plot(
        ok[KEY],
        100 * ok["breather_mean_fraction"],
        "s-",
        ms=3,
        color="C1",
        label="mean $E_{loc}$ after the primary pulse",
    )
    ax2.set_ylabel("mean $E_{loc}$ after the primary pulse (% of $E_{in}$)", color="C1")
    ax.axvline(eps, color="k", lw=0.8, ls="--", label=f"the detailed case, eps = {eps:g}")
    ax.set_title("which mass ratios trap energy at the interface (membrane)")
    # one legend for both axes, on the twin (drawn last) in headroom above
    # both curves, so it covers neither
    handles = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    for a in (ax, ax2):
        low, high = a.get_ylim()
        a.set_ylim(low, low + 1.3 * (high - low))
    ax2.legend(handles=handles, loc="upper left")

    ax = axes[0, 1]
    it = res.interface
    iw = wall.interface
    ax.semilogy(it["t"], it["breather_energy"] / e_in, color="0.6", lw=0.8, label="$E_b$ (last 4 granules + interface)")
    ax.semilogy(
        it["t"],
        np.maximum(localized_energy(it), 1e-12) / e_in,
        color="C3",
        lw=1.2,
        label="$E_{loc}$ (chain end at the interface)",
    )
    ax.semilogy(
        iw["t"],
        np.maximum(localized_energy(iw), 1e-12) / sw["e_in"],
        color="C0",
        lw=1.0,
        label="$E_{loc}$, eps = 1 on a wall (rebound)",
    )
    tp, life = s["breather_t_primary"], s["breather_lifetime"]
    ax.axvline(tp, color="k", lw=0.8, ls=":", label="end of the primary pulse")
    ax.axvspan(tp, tp + life, color="C3", alpha=0.08, label=f"lifetime {life:.1f} (scaled time)")
    ax.set_ylim(1e-4, 1.5)
    ax.set_xlim(0, float(it["t"].max()))
    ax.set_xlabel("t (scaled)")
    ax.set_ylabel("fraction of $E_{in}$")
    ax.set_title(f"eps = {eps:g} on the membrane: localised energy in time")
    ax.legend(loc="upper right")

    ax = axes[1, 0]
    wide = energy_map.pivot(on="granule", index="t", values="energy").sort("t")
    t = wide["t"].to_numpy()
    cols = [c for c in wide.columns if c != "t"]
    z = np.maximum(wide.select(cols).to_numpy().T / e_in, 1e-6)
    rows = [int(c) for c in cols]
    ax.pcolormesh(t, rows, z, norm=LogNorm(1e-3, 0.5), shading="nearest", cmap="magma")
    ax.axvline(tp, color="w", lw=0.8, ls=":")
    ax.axvline(tp + life, color="w", lw=0.8, ls=":")
    ax.set_yticks(rows)
    ax.set_xlim(10, 90)
    ax.set_xlabel("t (scaled)")
    ax.set_ylabel("granule (19 touches the membrane)")
    ax.set_title("energy of each of the last ten granules\n(dotted: primary pulse end, lifetime end)")
    fig.colorbar(ax.collections[0], ax=ax, label="granule energy / $E_{in}$")

    ax = axes[1, 1]
    centres, freqs, power = spec
    keep = freqs <= 1.5
    image = ax.pcolormesh(
        centres,
        freqs[keep],
        (power[:, keep] / power.max()).T,
        norm=LogNorm(1e-5, 1.0),
        shading="nearest",
        cmap="viridis",
    )
    if s["breather_frequency"]:
        ax.axhline(
            s["breather_frequency"],
            color="w",
            lw=0.8,
            ls="--",
            label=f"breather frequency {s['breather_frequency']:.3f} (cycles / scaled time)",
        )
    ax.axvline(tp, color="w", lw=0.8, ls=":", label="primary pulse end, lifetime end")
    ax.axvline(tp + life, color="w", lw=0.8, ls=":")
    ax.legend(loc="upper right", facecolor="0.25", labelcolor="w", framealpha=0.9)
    ax.set_xlim(10, 90)
    ax.set_xlabel("t, window centre (scaled)")
    ax.set_ylabel("frequency (cycles per scaled time unit)")
    fig.colorbar(image, ax=ax, label="power / its maximum")
    ax.set_title("spectrogram of the last two granules' velocities")
    fig.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path("results") / NAME), help="output folder")
    parser.add_argument("--eps", type=float, default=0.6, help="mass ratio of the detailed case (default 0.6)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 5 mass ratios in the sweep")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    grid = np.round(np.linspace(0.05, 1.0, 5 if args.quick else 39), 4)
    base = granrs.Scene.builtin(PAPER).with_values({"name": f"{NAME}_sweep", "output.granules": False})
    sweep = granrs.sweep(base, {KEY: grid}, out=out / "sweep", progress=sys.stderr.isatty())

    res = granrs.simulate(scene(args.eps, every=1), progress=False)
    wall = granrs.simulate(scene(1.0, "wall", every=1), progress=False)
    res.write(out / f"breather_{args.eps:g}", overwrite=True)
    wall.write(out / "rebound_wall", overwrite=True)
    emap = granule_energy(res)
    emap.write_parquet(out / "granule_energy.parquet")

    g = res.granules
    n = int(res.scene.get("chains.0.granules"))
    velocities = [g.filter(pl.col("granule") == i).sort("t") for i in (n - 2, n - 1)]
    t = velocities[0]["t"].to_numpy()
    parts = [spectrogram(t, v["v"].to_numpy()) for v in velocities]
    centres, freqs = parts[0][0], parts[0][1]
    power = parts[0][2] + parts[1][2]
    pl.DataFrame(
        {
            "t": np.repeat(centres, freqs.size),
            "frequency": np.tile(freqs, centres.size),
            "power": power.ravel(),
        }
    ).write_parquet(out / "spectrogram.parquet")

    s, sw = res.summary, wall.summary
    ok = sweep.filter(pl.col("error").is_null())
    best = ok.sort("breather_lifetime", descending=True).row(0, named=True)
    # the spectrogram's peak frequency while the breather lives
    alive = (centres > s["breather_t_primary"] + WINDOW / 2) & (
        centres < s["breather_t_primary"] + s["breather_lifetime"] - WINDOW / 2
    )
    ridge = float(freqs[1:][np.argmax(power[alive][:, 1:].sum(axis=0))]) if alive.any() else None
    numbers = {
        "eps": args.eps,
        "breather": {k: s.get(k) for k in METRICS},
        "rebound_wall_eps_1": {k: sw.get(k) for k in METRICS},
        "spectrogram_peak_frequency_alive": ridge,
        "sweep_longest_lifetime": {
            "eps": best[KEY],
            "lifetime": best["breather_lifetime"],
            "contact_time": best["contact_time"],
        },
        "sweep": {
            f"{row[KEY]:g}": {
                "lifetime": row["breather_lifetime"],
                "lifetime_contacts": row["breather_lifetime"] / row["contact_time"],
                "mean": row["breather_mean_fraction"],
                "mean_alive": row["breather_mean_alive_fraction"],
            }
            for row in ok.sort(KEY).iter_rows(named=True)
        },
        "wall_seconds": time.perf_counter() - started,
    }
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    figure(sweep, res, wall, emap, (centres, freqs, power), args.eps, out / f"{NAME}.png")

    def line(label: str, m: dict[str, Any]) -> str:
        f = m["breather_frequency"]
        return (
            f"{label}: t_primary {m['breather_t_primary']:.1f}, lifetime {m['breather_lifetime']:.1f} "
            f"({m['breather_lifetime'] / m['contact_time']:.1f} contact times), peak after {m['breather_peak_after_fraction']:.3f}, "
            f"mean {m['breather_mean_fraction']:.4f}, mean alive {m['breather_mean_alive_fraction']:.3f}, "
            f"frequency {'n/a' if f is None else format(f, '.3f')}"
        )

    print(line(f"membrane eps = {args.eps:g}", s))
    print(line("wall eps = 1 (rebound)", sw))
    print(f"spectrogram peak while alive: {ridge}")
    print(f"longest lifetime in the sweep: eps = {best[KEY]:g} ({best['breather_lifetime']:.1f})")
    print(f"wrote {out}/ in {numbers['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
