"""Checks of the numpy reference implementation of the iterative scheme
(benchmarks/numpy_iterative.py) on its own - without granrs."""

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))

import numpy_iterative as ni  # noqa: E402


def test_own_j1_matches_known_values():
    x = np.array([1.0, 2.0, 10.0, 3.8317059702075125, 50.0, 100.0, -2.0])
    ref = np.array(
        [
            0.44005058574493355,  # J1(1)
            0.5767248077568734,  # J1(2)
            0.04347274616886144,  # J1(10)
            0.0,  # first zero of J1
            -0.09751182812517113,  # J1(50)
            -0.0771453520141122,  # J1(100)
            -0.5767248077568734,  # odd function
        ]
    )
    assert np.allclose(ni._j1_own(x), ref, rtol=0, atol=1e-14)
    # small argument: J1(x) ~ x/2 - x^3/16
    z = np.array([1e-8, 1e-3])
    assert np.allclose(ni._j1_own(z), z / 2 - z**3 / 16, rtol=1e-13, atol=0)
    # the trapezoidal and asymptotic branches meet at |x| = 40
    # (the step across the seam matches the step just below it)
    a, b, c = ni._j1_own(np.array([40.0 - 3e-9, 40.0 - 1e-9, 40.0 + 1e-9]))
    assert abs((c - b) - (b - a)) < 1e-13
    try:
        from scipy.special import j1
    except ImportError:
        return
    xs = np.linspace(0.01, 80.0, 2001)
    assert np.max(np.abs(ni._j1_own(xs) - j1(xs))) < 1e-14


def test_one_minus_sinc_is_cancellation_free():
    x = np.array([1e-6, 1e-3, 0.3, 0.49, 0.51, 2.0])
    # reference from the alternating series in exact-ish arithmetic via many terms
    ref = []
    for xi in x:
        t, total = 1.0, 0.0
        for j in range(1, 30):
            t *= -xi * xi / ((2 * j) * (2 * j + 1))
            total -= t
        ref.append(total)
    assert np.allclose(ni._one_minus_sinc(x), ref, rtol=1e-13, atol=0)


def test_centred_contact_keeps_odd_odd_modes():
    phi, w, M = ni.membrane_modes(200.0, 200.0, 0.1, 0.1, 0.001, 256, 256, 100.0, 100.0, a=2.0)
    assert phi.size == 128 * 128
    assert M == pytest.approx(0.1 * 200 * 200 / 4)
    assert np.all(w > 0)


def test_wall_limit_single_granule_hertz_rebound():
    # rigid wall: elastic rebound, Hertz contact time 2 d_max/V int_0^1 (1 - x^2.5)^-1/2 dx
    dt = 0.005
    r = ni.simulate_iterative([1.0], 1.0, 1.0, 1.0, dt, int(6 / dt), boundary="wall")
    assert r["v"][0] == pytest.approx(-1.0, abs=1e-6)
    on = np.nonzero(r["force_b"])[0]
    d_max = (5.0 / 4.0) ** 0.4
    integral = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
    assert (on[-1] - on[0] + 1) * dt == pytest.approx(2 * d_max * integral, abs=2 * dt)


def test_stiff_foundation_membrane_acts_like_a_wall():
    # a very stiff Winkler foundation makes the membrane nearly rigid: the
    # granule rebounds with nearly all its energy, the membrane keeps ~none
    r = ni.simulate_iterative(
        [1.0], 1.0, 1.0, 1.0, 0.01, 600, Lx=10.0, Ly=10.0, rho=1.0, T=1.0, k_f=1e4, mmax=15, nmax=15, a=0.5
    )
    assert r["modes"] == 64
    assert r["v"][0] == pytest.approx(-1.0, abs=1e-5)
    assert r["boundary"] / r["e_in"] < 1e-6
    # a soft foundation keeps visibly more
    soft = ni.simulate_iterative(
        [1.0], 1.0, 1.0, 1.0, 0.01, 600, Lx=10.0, Ly=10.0, rho=1.0, T=1.0, k_f=10.0, mmax=15, nmax=15, a=0.5
    )
    assert soft["boundary"] / soft["e_in"] > 1e-3


def _tiny(dt):
    return ni.simulate_iterative(
        ni.dimer_masses(4, 0.5),
        1.0,
        1.0,
        1.0,
        dt,
        int(round(20 / dt)),
        Lx=20.0,
        Ly=20.0,
        rho=0.1,
        T=0.1,
        k_f=0.001,
        mmax=15,
        nmax=15,
        a=1.0,
    )


def test_energy_error_is_second_order():
    e1 = _tiny(0.02)
    e2 = _tiny(0.01)
    # the chain hands most of its energy to the membrane in this scene
    assert e2["boundary"] / e2["e_in"] > 0.5
    ratio = e1["energy_error"] / e2["energy_error"]
    assert 3.5 < ratio < 4.5
    assert e2["newton_max_residual"] <= 1e-12


def test_flux_integral_equals_boundary_energy():
    r = _tiny(0.005)
    F, w = r["force_b"], r["w_contact"]
    work = float(np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(w)))
    assert work == pytest.approx(r["boundary"], rel=1e-4)


def test_agrees_with_granrs_iterative_when_installed():
    # the benchmark's fairness premise, on a tiny scene: same algorithm, same numbers
    core = pytest.importorskip("granrs._core")
    import json

    scene = {
        "units": "scaled",
        "t_end": 20.0,
        "boundary": {
            "kind": "membrane",
            "size": [20.0, 20.0],
            "density": 0.1,
            "tension": 0.1,
            "foundation": 0.001,
            "modes": [15, 15],
            "load": "disk",
            "patch_radius": 1.0,
            "merge_degenerate": False,
        },  # the numpy code integrates every kept mode
        "chains": [
            {
                "kind": "dimer",
                "granules": 4,
                "mass_ratio": 0.5,
                "first": "heavy",
                "heavy_mass": 1.0,
                "stiffness": 1.0,
                "boundary_stiffness": 1.0,
                "at": [10.0, 10.0],
                "velocity": 1.0,
            }
        ],
        "solver": {"method": "iterative", "dt": 0.01, "iteration_tolerance": 1e-12},
        "output": {"every": 2000, "energy": False, "interface": False, "granules": False},
    }
    _, stats = core.simulate(json.dumps(scene))
    r = _tiny(0.01)
    assert int(stats["modes"]) == r["modes"]
    assert int(stats["steps"]) == r["steps"]
    assert r["boundary"] == pytest.approx(stats["e_boundary_end"], rel=1e-10)
    assert r["e_chains_end"] == pytest.approx(stats["e_chains_end"], rel=1e-10)
    assert r["energy_error"] == pytest.approx(stats["energy_error"], rel=1e-6)
