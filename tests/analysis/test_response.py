"""Response curves: the derivative, Y from a linear F(L), and transitions on synthetic curves."""

import numpy as np
import pandas as pd
import pytest

from omm_coreshell.analysis.response import (
    find_transitions,
    noise_sigma,
    reference_value,
    response_curves,
    smooth_derivative,
    youngs_modulus,
)

X = np.linspace(1.0, 0.8, 801)  # L/L0 in report order (compression)


def test_derivative_of_a_noisy_quadratic():
    rng = np.random.default_rng(0)
    y = 3 * X**2 - X + rng.normal(0, 1e-3, X.shape)
    d = smooth_derivative(X, y, width=0.02)
    inner = slice(50, -50)
    err = d[inner] - (6 * X[inner] - 1)
    assert np.sqrt(np.mean(err**2)) < 0.03 and abs(err.mean()) < 0.005
    # the plain finite difference of the same data is far noisier
    assert np.std(np.gradient(y, X)[inner] - (6 * X[inner] - 1)) > 5 * np.std(d[inner] - (6 * X[inner] - 1))


def test_noise_sigma_of_white_noise_on_a_trend():
    rng = np.random.default_rng(1)
    y = np.sin(5 * X) + rng.normal(0, 0.01, X.shape)
    assert noise_sigma(y) == pytest.approx(0.01, rel=0.1)


def test_youngs_modulus_from_a_linear_force():
    # F = (Y A / L0) (L0 - L), A = 2 pi R0 t, plus thermal noise of 2% of the largest force
    L0, R0, t, Y = 200.0, 10.0, 0.23, 1.7e5
    A = 2 * np.pi * R0 * t
    L = X * L0
    F = Y * A / L0 * (L0 - L)
    rng = np.random.default_rng(2)
    F_noisy = F + rng.normal(0, 0.02 * F.max(), F.shape)
    Ys = youngs_modulus(L, F_noisy, L0, R0, t, width=0.05 * L0)
    assert np.nanmedian(Ys) == pytest.approx(Y, rel=0.02)
    assert np.all(np.abs(Ys[40:-40] / Y - 1) < 0.1)


def test_response_curves_columns_and_references():
    L0, R0, t = 40.0, 6.0, 0.23
    rng = np.random.default_rng(3)
    F = 1e3 * (1 - X) + rng.normal(0, 0.1, X.shape)
    report = pd.DataFrame(
        {
            "step": np.arange(len(X)) * 100,
            "L_over_L0": X,
            "E_stretch": 2.0 + 50 * (1 - X),
            "E_bend": 1.0 + 10 * (1 - X),
            "E_total": 5 + 100 * (1 - X),
            "F_wall": F,
        }
    )
    c = response_curves(report, L0, R0, t, width=0.02)
    assert list(c.columns) == ["step", "L_over_L0", "Eb_Es", "E_tot_over_E0", "F_over_F0", "Y"]
    assert c["Eb_Es"].to_numpy() == pytest.approx((1.0 + 10 * (1 - X)) / (2.0 + 50 * (1 - X)))
    assert reference_value(X, c["E_tot_over_E0"].to_numpy()) == pytest.approx(1.0)
    assert c.attrs["F_0"] == pytest.approx(1e3 * 0.01, rel=0.02)
    # F = 1e3 (1 - L/L0) => dF/dL = -1e3 / L0, Y = 1e3 / A
    assert np.nanmedian(c["Y"]) == pytest.approx(1e3 / (2 * np.pi * R0 * t), rel=0.02)


def smooth_curve(rng, noise=0.01):
    return 2 + 5 * (1 - X) + 20 * (1 - X) ** 2 + 0.3 * np.sin(30 * X) + rng.normal(0, noise, X.shape)


def test_a_jump_is_found_where_it_is():
    rng = np.random.default_rng(4)
    y = smooth_curve(rng) - 0.4 * (X < 0.93)  # the energy drops by 0.4 at L/L0 = 0.93
    tr = find_transitions(X, y, "E_tot")
    jumps = [t for t in tr if t.kind == "jump"]
    assert len(jumps) == 1
    assert jumps[0].x == pytest.approx(0.93, abs=0.001)
    assert jumps[0].after - jumps[0].before == pytest.approx(-0.4, abs=0.03)
    assert not [t for t in tr if t.kind == "kink"]


def test_a_kink_is_found_where_it_is():
    rng = np.random.default_rng(5)
    y = smooth_curve(rng) + 15 * np.maximum(0, 0.95 - X)  # the slope changes by 15 at L/L0 = 0.95
    tr = find_transitions(X, y, "Eb_Es")
    assert [t.kind for t in tr] == ["kink"]
    assert tr[0].x == pytest.approx(0.95, abs=0.003)
    # slopes in d y / d(L/L0): the curve steepens by -15 going towards smaller L/L0
    assert tr[0].after - tr[0].before == pytest.approx(-15, abs=3)


@pytest.mark.parametrize("seed", range(5))
def test_no_transition_on_a_smooth_noisy_curve(seed):
    rng = np.random.default_rng(10 + seed)
    assert find_transitions(X, smooth_curve(rng, noise=0.02), "F") == []


def test_a_jump_and_a_kink_on_one_curve():
    rng = np.random.default_rng(6)
    y = smooth_curve(rng) - 0.5 * (X < 0.85) + 15 * np.maximum(0, 0.95 - X)
    tr = find_transitions(X, y, "F")
    assert [(t.kind, round(t.x, 2)) for t in tr] == [("kink", 0.95), ("jump", 0.85)]


def test_a_jump_while_x_holds_still_is_found():
    """An adaptive run holds its wall: x repeats over many rows while y relaxes. The windows with one
    x are singular least-squares problems; the drop is still found, at the held x."""
    rng = np.random.default_rng(3)
    x = np.concatenate([np.linspace(1.0, 0.95, 120), np.full(40, 0.95), np.linspace(0.95, 0.9, 120)])
    y = np.where(np.arange(len(x)) < 140, 100.0 * (1.0 - x), 2.0 + 100.0 * (1.0 - x) - 3.0)
    y = y + rng.normal(0.0, 0.05, len(x))
    found = find_transitions(x, y, "F", kinds=("jump",))
    assert found and abs(found[0].x - 0.95) < 1e-9
    assert found[0].after < found[0].before
