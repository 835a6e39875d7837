"""omm_coreshell.analysis.summaries: the modes' onsets, a value read at L/L0 and the force curve in
numbers, against hand computations."""

import math

import numpy as np
import pandas as pd
import pytest

from omm_coreshell.analysis.summaries import force_summary, mode_onsets, value_at


def test_mode_onsets_order_and_region_energy():
    modes = pd.DataFrame(
        {
            "L_over_L0": [0.99, 0.97, 0.95, 0.93, 0.91],
            "modes": ["smooth", "groove", "groove;diamond", "diamond;sagging", "sagging"],
            "Eb_Es": [0.01, 0.1, 0.2, 0.3, 0.4],
            "groove_Eb_Es": [np.nan, 1.0, 3.0, np.nan, np.nan],
            "diamond_Eb_Es": [np.nan, np.nan, 2.0, 4.0, np.nan],
        }
    )
    on = mode_onsets(modes)
    assert list(on["mode"]) == ["smooth", "groove", "diamond", "sagging"]
    assert list(on["L_first"]) == [0.99, 0.97, 0.95, 0.93]
    assert list(on["L_last"]) == [0.99, 0.95, 0.93, 0.91]
    assert on.set_index("mode")["Eb_Es_median"]["groove"] == 2.0
    assert on.set_index("mode")["Eb_Es_median"]["diamond"] == 3.0
    assert np.isnan(on.set_index("mode")["Eb_Es_median"]["sagging"])  # no region energies given
    assert on.set_index("mode")["Eb_Es_shell"]["sagging"] == pytest.approx(0.35)


def test_force_summary_recovers_a_known_modulus():
    """A linear loading branch F = k (L0 - L_shell) up to a peak, then a drop: Y = k L0 / A."""
    L0, R0, t, k = 40.0, 6.0, 0.23, 3.0e4
    d = np.linspace(0, 2, 201)
    F = np.where(d <= 1.5, k * d, 0.6 * k * d)
    report = pd.DataFrame({"L": L0 - d, "L_shell": L0 - d, "F_wall": F})
    tr = pd.DataFrame(
        {"L_over_L0": [1 - 1.5 / L0], "kind": ["jump_F"], "before": [k * 1.5], "after": [0.9 * k]}
    )
    out = force_summary(report, tr, L0, R0, t, ks=2e5)
    assert out["Y_initial"] == pytest.approx(k * L0 / (2 * np.pi * R0 * t), rel=1e-9)
    assert out["F_max"] == pytest.approx(1.5 * k)
    assert out["dL_first_jump"] == pytest.approx(1.5)
    assert out["Y_lattice"] == pytest.approx(2 * 2e5 / (math.sqrt(3) * t))


def test_value_at_interpolates_either_direction():
    x = np.linspace(1.0, 0.8, 21)
    y = 3 * x + 1
    assert value_at(x, y, [0.95, 0.81]) == pytest.approx([3.85, 3.43])
    assert np.isnan(value_at(x, y, [0.5])[0])
