"""Several chains on one membrane (granrs.chains): the boundary wave from an
excited chain reaches unexcited chains at distance d after d / c, and, on a
membrane without foundation, does not push them (w >= 0 before the edge
reflections arrive).

One run of about 1.5 s: a 24 x 24 membrane, 96 x 96 mode counts, three
single-granule chains on one line (one excited, receivers at d = 6 and 12)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest

import granrs

try:
    from granrs import chains
except ImportError:  # an installed package built before chains.py existed
    granrs.__path__.append(str(Path(__file__).resolve().parents[1] / "python" / "granrs"))
    from granrs import chains

L, MODES, PATCH = 24.0, 96, 0.1
TENSION, DENSITY = 4.0, 1.0  # c = 2
C = math.sqrt(TENSION / DENSITY)
SOURCE_X, Y0 = 5.0, 12.0
DISTANCES = (6.0, 12.0)


def granule(x: float, velocity: float) -> dict:
    # A light, stiff granule: its impact is over in ~0.01 time units, an
    # impulse for the membrane.
    return {
        "kind": "homogeneous",
        "granules": 1,
        "heavy_mass": 1e-3,
        "stiffness": 1.0,
        "boundary_stiffness": 1e3,
        "at": [x, Y0],
        "velocity": velocity,
    }


@pytest.fixture(scope="module")
def run():
    scene = granrs.Scene.from_dict(
        {
            "units": "scaled",
            "t_end": 9.0,
            "boundary": {
                "kind": "membrane",
                "size": [L, L],
                "density": DENSITY,
                "tension": TENSION,
                "foundation": 0.0,
                "modes": [MODES, MODES],
                "load": "disk",
                "patch_radius": PATCH,
            },
            "chains": [granule(SOURCE_X, 1.0)] + [granule(SOURCE_X + d, 0.0) for d in DISTANCES],
            "solver": {"method": "splitting", "dt": 5e-4},
            "output": {"every": 10, "granules": False},
        }
    )
    return granrs.simulate(scene)


def test_arrival_time_is_distance_over_wave_speed(run):
    table = chains.arrival_times(run)
    assert table["chain"].to_list() == [0, 1, 2]
    assert table["source"].to_list() == [0, 0, 0]
    rec = table.filter(pl.col("chain") > 0).sort("distance")
    assert rec["distance"].to_list() == pytest.approx(list(DISTANCES))
    assert rec["d_over_c"].to_list() == pytest.approx([d / C for d in DISTANCES])
    # The onset of the source's contact is the first recorded sample.
    assert rec["t_onset"][0] == pytest.approx(0.005)
    # Arrival within a few percent of d/c (measured: 0.969 and 0.985 of d/c;
    # early by a constant ~0.09 time units, the front smoothing of the
    # truncated mode set and the load disks).
    ratios = rec["ratio"].to_numpy()
    assert np.all(np.abs(ratios - 1.0) < 0.04), ratios
    # The offset is the same at both distances: the slope of the delay
    # against d/c is the wave speed to 1%.
    delay, doc = rec["delay"].to_numpy(), rec["d_over_c"].to_numpy()
    assert (delay[1] - delay[0]) / (doc[1] - doc[0]) == pytest.approx(1.0, abs=0.01)
    # The direct wave is timed: its window ends before the first edge
    # reflection could arrive, and the arrival is inside it.
    assert np.all(rec["t_arrival"].to_numpy() < rec["t_window_end"].to_numpy())
    assert rec["t_window_end"].to_list() == pytest.approx([0.005 + 16.0 / C, 0.005 + 22.0 / C])


def test_no_energy_received_before_reflections(run):
    # A compressive pulse moves a membrane without foundation away from the
    # receivers (w >= 0 in the direct wave): they are not pushed.
    arrivals = chains.arrival_times(run)
    received = chains.energy_received(run)
    assert received["chain"].to_list() == [1, 2]
    assert np.all(received["max_fraction"].to_numpy() < 1e-7)
    interface = run.interface
    for j in (1, 2):
        row = arrivals.filter(pl.col("chain") == j)
        # The inverted reflection from the left edge arrives at t_window_end
        # (its smoothed front a little earlier): look before it.
        end = row["t_window_end"][0] - 0.25
        rows = interface.filter((pl.col("chain") == j) & (pl.col("t") < end))
        t, w = rows["t"].to_numpy(), rows["w_contact"].to_numpy()
        # Behind the front the direct wave moves the membrane away from the
        # receiver only.
        behind = t > row["t_arrival"][0] + 0.25
        assert behind.sum() > 100 and w[behind].min() > 0.0
        # Ahead of it, the truncated mode set's band-limited front dips below
        # zero (Gibbs; measured: 10% of the peak just before the front at
        # d = 6): the only push the receivers get, and a tiny one (above).
        assert w.min() > -0.15 * w.max()
        assert rows["force"].max() < 1e-3 * interface.filter(pl.col("chain") == 0)["force"].max()


def test_threshold_crossing_rules():
    t = np.linspace(0.0, 10.0, 101)
    w = np.where(t < 2.0, 0.02 * np.sin(5 * t), 0.0) + np.exp(-((t - 6.0) ** 2))
    # The small early precursor is ignored: the crossing is on the rise to
    # the peak at t = 6, where exp(-(t-6)^2) = 0.1, t = 6 - sqrt(ln 10).
    assert chains.threshold_crossing(t, w, 0.1) == pytest.approx(6.0 - math.sqrt(math.log(10.0)), abs=0.01)
    # A window before the main peak times the precursor instead.
    assert chains.threshold_crossing(t, w, 0.5, t_max=3.0) < 2.0
    assert chains.threshold_crossing(t, 0 * w) is None


def test_arrival_relative_to_the_source_w(run):
    table = chains.arrival_times(run, threshold=0.2)
    src = table.filter(pl.col("chain") == 0)
    assert src["delay_w"][0] == 0.0
    rec = table.filter(pl.col("chain") > 0)
    assert np.all(np.abs(rec["delay_w"].to_numpy() / rec["d_over_c"].to_numpy() - 1.0) < 0.05)


def test_a_chain_driven_by_a_pulse_or_a_striker_is_excited():
    # the core counts a pulse, a force table, a striker and initial
    # velocities as excitation; so does the analysis (not velocity alone)
    driven = {**granule(SOURCE_X, 0.0), "pulse": {"amplitude": 1.0, "duration": 0.05}}
    struck = {**granule(SOURCE_X + 6.0, 0.0), "striker": {"mass": 1e-3, "velocity": 1.0}}
    quiet = granule(SOURCE_X + 12.0, 0.0)
    scene = granrs.Scene.from_dict(
        {
            "units": "scaled",
            "t_end": 0.2,
            "boundary": {
                "kind": "membrane",
                "size": [L, L],
                "density": DENSITY,
                "tension": TENSION,
                "modes": [16, 16],
                "load": "disk",
                "patch_radius": PATCH,
            },
            "chains": [driven, struck, quiet],
            "solver": {"method": "iterative", "dt": 2e-4},
        }
    )
    assert chains.excited_chains(granrs.simulate(scene, progress=False)) == [0, 1]
