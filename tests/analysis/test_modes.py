"""Mode detection on synthetic shells built analytically, with noise.

Each shell is the lattice of R0 = 6 (N = 38), L0 = 40 (M = 47) with a radial
pattern w(s, phi) written down in closed form (or, for sagging, a meridian
folded back over itself), plus Gaussian noise of 0.03 sigma on every
coordinate (three times the thermal roughness seen at T* = 0.01).
"""

import numpy as np
import pytest

from omm_coreshell.analysis.modes import MODES, ModeCriteria, detect_modes, find_folds
from omm_coreshell.model.lattice import ShellLattice

R0 = 6.0
LAT = ShellLattice(n_per_ring=38, n_rings=47, R0=R0)
H = LAT.ring_spacing
S = LAT.ring * H  # material height of each bead
PHI = LAT.reference_angle
TOP = S.max()
NOISE = 0.03


def shell(w=None, z=None, r=None, seed=0, squeeze=0.97):
    """Positions from a radial displacement w (per bead) or explicit r, z; uniformly squeezed by `squeeze`."""
    rng = np.random.default_rng(seed)
    rr = R0 + (0 if w is None else w) if r is None else r
    zz = S * squeeze if z is None else z
    x = np.column_stack([rr * np.cos(PHI), rr * np.sin(PHI), zz])
    return x + rng.normal(0, NOISE, x.shape)


def taper(lo, hi, width=2.0):
    """A smooth indicator of lo < s < hi (per bead)."""
    return 0.5 * (np.tanh((S - lo) / width) - np.tanh((S - hi) / width))


def helix_ridges(amp=0.5, m=2, alpha=np.deg2rad(35), hand=+1, width=1.5):
    """m parallel Gaussian ridges on helices phi = hand * s tan(alpha) / R0 + 2 pi l / m."""
    psi = PHI - hand * S * np.tan(alpha) / R0
    d = np.angle(np.exp(1j * m * psi)) / m * R0 * np.cos(alpha)  # distance to the nearest ridge
    return amp * np.exp(-((d / width) ** 2))


def diamond(amp=0.4, m=3, wavelength=10.0):
    return amp * np.cos(m * PHI) * np.cos(2 * np.pi * S / wavelength) - 0.3 * amp


def wrinkle(amp=0.1, m=8, wavelength=4.0):
    return amp * np.cos(m * PHI) * np.cos(2 * np.pi * S / wavelength)


def rings(amp=0.3, wavelength=6.0):
    return amp * np.cos(2 * np.pi * S / wavelength)


def groove(depth=0.4, at=TOP - 2.5, width=1.5):
    return -depth * np.exp(-(((S - at) / width) ** 2))


def folded_meridian(folds, rho=0.55, squeeze=0.97):
    """(r, z) per bead of a shell folded back over itself at each (s_start, overlap) in folds.

    The meridian, parametrised by arc length = the material height s, runs up at
    R0, turns outward through a half circle of radius rho, runs down for
    `overlap`, turns outward and up again through a half circle, and goes on up
    2 rho further out (a rolled-up sleeve; each fold is one sagging)."""
    segments, pos = [], 0.0
    for s0, overlap in folds:
        segments += [("line", s0 - pos), ("turn", np.pi * rho), ("line", overlap), ("turn", np.pi * rho)]
        pos = s0 + 2 * np.pi * rho + overlap
    segments.append(("line", TOP - pos + 1.0))
    r, z = np.empty_like(S), np.empty_like(S)
    s_start, r0, z0, direction = 0.0, R0, 0.0, 1.0
    for kind, length in segments:
        sel = (S >= s_start) & (S < s_start + length)
        t = S[sel] - s_start
        if kind == "line":
            r[sel], z[sel] = r0, z0 + direction * squeeze * t
            z0 += direction * squeeze * length
        else:
            a = t / rho
            r[sel], z[sel] = r0 + rho * (1 - np.cos(a)), z0 + direction * rho * np.sin(a)
            r0, direction = r0 + 2 * rho, -direction
        s_start += length
    return r, z


def modes_of(x, **kw):
    return detect_modes(x, LAT, R0, R_in=R0 - 1.0, **kw)


# -- single modes ------------------------------------------------------------------------------


def test_plain_cylinder_is_smooth():
    fm = modes_of(shell())
    assert fm.modes == {"smooth"} and fm.n_sagging == 0


@pytest.mark.parametrize("hand", [+1, -1])
def test_spiral_one_handed(hand):
    fm = modes_of(shell(helix_ridges(hand=hand)))
    assert fm.modes == {"spiral"}
    assert fm.wavenumbers["spiral"]["hand"] == ("+" if hand > 0 else "-")
    assert fm.wavenumbers["spiral"]["m"] == 2


def test_diamond_both_handednesses():
    fm = modes_of(shell(diamond()))
    assert fm.modes == {"diamond"}
    wn = fm.wavenumbers["diamond"]
    assert wn["m_plus"] == wn["m_minus"] == 3
    assert wn["k_plus"] == pytest.approx(2 * np.pi / 10.0, rel=0.15)


def test_ladder_is_helices_plus_rings():
    fm = modes_of(shell(helix_ridges() + rings()))
    assert fm.modes == {"ladder"}


def test_wrinkle_short_ripples():
    fm = modes_of(shell(wrinkle()))
    assert fm.modes == {"wrinkle"}
    assert fm.wavenumbers["wrinkle"]["m"] == 8


def test_groove_at_the_moving_end():
    fm = modes_of(shell(groove()))
    assert fm.modes == {"groove"}
    z_lo, z_hi = fm.regions["groove"]
    # the indentation is at s = TOP - 2.5 (width 1.5), squeezed by 0.97
    assert z_lo < 0.97 * (TOP - 2.5) < z_hi
    assert z_lo > 0.97 * (TOP - 8)


def test_one_sagging():
    r, z = folded_meridian([(30.0, 4.0)])
    fm = modes_of(shell(r=r, z=z))
    assert fm.modes == {"sagging"} and fm.n_sagging == 1
    z_lo, z_hi = fm.regions["sagging"]
    assert z_lo == pytest.approx(0.97 * 30 - 4, abs=1.5) and z_hi == pytest.approx(0.97 * 30 + 1, abs=1.5)


def test_two_saggings():
    r, z = folded_meridian([(14.0, 3.0), (28.0, 3.0)])
    fm = modes_of(shell(r=r, z=z))
    assert fm.modes == {"sagging"} and fm.n_sagging == 2
    (lo1, hi1), (lo2, hi2) = fm.folds
    assert hi1 == pytest.approx(0.97 * 14 + 1, abs=1.5) and lo1 == pytest.approx(0.97 * 14 - 3, abs=1.5)
    assert hi2 > lo2 > hi1


def test_fold_runs_of_a_reversed_profile():
    zbar = np.array([0, 1, 2, 3, 2.5, 2.0, 1.5, 2.5, 3.5, 4.5, 4.0, 5.0])
    assert find_folds(zbar, 1.0) == [(3, 6), (9, 10)]


# -- coexisting modes and where they sit -------------------------------------------------------


def test_spiral_on_the_moving_half_only():
    fm = modes_of(shell(helix_ridges() * taper(TOP / 2, TOP + 10)))
    assert fm.modes == {"spiral"}
    z_lo, z_hi = fm.regions["spiral"]
    assert z_hi == pytest.approx(0.97 * TOP, abs=1.0)
    assert 0.97 * TOP / 2 - 8 < z_lo < 0.97 * TOP / 2 + 6


def test_diamond_and_wrinkle_coexist():
    fm = modes_of(shell(diamond() + wrinkle()))
    assert fm.modes == {"diamond", "wrinkle"}


def test_sagging_and_diamond_coexist():
    r, z = folded_meridian([(32.0, 3.0)])
    w = diamond() * taper(-10, 20)
    fm = modes_of(shell(r=r + w, z=z))
    assert fm.modes == {"sagging", "diamond"} and fm.n_sagging == 1
    assert fm.regions["diamond"][1] < fm.regions["sagging"][0]


def test_groove_and_spiral_coexist():
    fm = modes_of(shell(groove() + helix_ridges() * taper(-10, 24)))
    assert fm.modes == {"groove", "spiral"}


def test_noise_alone_is_not_a_mode_at_larger_noise():
    # ten times the thermal roughness: still nothing but smooth
    rng = np.random.default_rng(3)
    x = shell() + rng.normal(0, 0.07, (LAT.n_beads, 3))
    assert modes_of(x).modes == {"smooth"}


def test_thresholds_are_what_decides():
    # the same spiral is smooth with a threshold just above its amplitude, a spiral just below;
    # its amplitude (sqrt(2) rms of the pattern) is below the ridges' height 0.5 since they are narrow
    x = shell(helix_ridges(amp=0.5))
    a = modes_of(x).amplitude["spiral"]
    strong = modes_of(x, criteria=ModeCriteria(a_min=0.9 * a))
    weak = modes_of(x, criteria=ModeCriteria(a_min=1.1 * a))
    assert strong.modes == {"spiral"} and weak.modes == {"smooth"}
    assert 0.1 < a < 0.5


def test_label_order():
    fm = modes_of(shell(diamond() + wrinkle()))
    assert fm.label() == ";".join(m for m in MODES if m in fm.modes)


def test_mirror_image_flips_the_handedness_only():
    # mirror y -> -y and relabel the beads (column u takes the place of -u): a spiral's
    # handedness flips, a diamond stays a diamond
    relabel = LAT.index(LAT.ring, -LAT.column)
    flip = np.array([1.0, -1.0, 1.0])
    x = shell(helix_ridges(hand=+1))
    fm, fm_m = modes_of(x), modes_of((x * flip)[relabel])
    assert fm.modes == fm_m.modes == {"spiral"}
    assert (fm.wavenumbers["spiral"]["hand"], fm_m.wavenumbers["spiral"]["hand"]) == ("+", "-")
    x = shell(diamond())
    assert modes_of((x * flip)[relabel]).modes == {"diamond"}


def test_ladder_rungs_alone_are_grooves_not_ladder():
    # periodic rings without the spiral rails: circumferential grooves
    fm = modes_of(shell(rings()))
    assert fm.modes == {"groove"}


def test_no_core_uses_the_shells_own_axis():
    # without a core the axis is the frame's centroid: a shifted shell reads the same
    x = shell(helix_ridges()) + np.array([1.5, -0.7, 0.0])
    assert detect_modes(x, LAT, R0, R_in=None).modes == {"spiral"}
    assert modes_of(x).modes != {"spiral"}  # measured from the wrong axis it is not a spiral


# -- the whole shell bent sideways (thick shells; tests/analysis/test_modes_real.py has real frames) --


def whole_shell_bulge(amp=0.4, turns=0.5, hand=+1):
    """The shell's rings pushed sideways by amp toward the azimuth hand * 2 pi turns s / TOP: a bulge
    along the whole shell whose crest winds by `turns` turns end to end (0: a plain sideways bend)."""
    return amp * np.cos(PHI - hand * 2 * np.pi * turns * S / TOP)


@pytest.mark.parametrize("hand", [+1, -1])
def test_a_winding_whole_shell_bulge_is_an_m1_spiral(hand):
    fm = modes_of(shell(whole_shell_bulge(hand=hand)))
    assert fm.modes == {"spiral"}
    wn = fm.wavenumbers["spiral"]
    assert wn["m"] == 1 and wn["hand"] == ("+" if hand > 0 else "-")
    # half a turn over the rings of the bulge (all of them): pi, less the smoothing at the ends
    assert fm.bulge["winding"] == pytest.approx(hand * np.pi, rel=0.15)
    assert fm.amplitude["spiral"] == pytest.approx(0.4, rel=0.1)


def test_a_whole_shell_bulge_that_does_not_wind_is_a_bend():
    fm = modes_of(shell(whole_shell_bulge(turns=0.0)))
    assert fm.modes == {"bend"} and abs(fm.bulge["winding"]) < 0.1


def test_rings_across_a_bend_are_a_ladder():
    fm = modes_of(shell(whole_shell_bulge(turns=0.0) + rings()))
    assert fm.modes == {"ladder"}
    assert fm.wavenumbers["ladder"]["k_rungs"] == pytest.approx(2 * np.pi / 6.0, rel=0.15)


def test_rings_at_the_shortest_wavelength_are_wrinkles_when_t_is_known():
    # rings 6 sigma apart: grooves without t (above); with t = 0.7 the shortest buckling wavelength
    # is 2 pi sqrt(6 * 0.7) / (12 * 8 / 9)^(1/4) = 7.1 sigma, so they are axisymmetric wrinkles
    fm = modes_of(shell(rings()), t=0.7)
    assert fm.modes == {"wrinkle"} and fm.wavenumbers["wrinkle"]["m"] == 0
    # and rings much longer than that are still grooves (t = 0.05: 1.9 sigma)
    assert modes_of(shell(rings()), t=0.05).modes == {"groove"}


def test_an_end_ring_tucked_under_its_neighbour_is_no_sagging():
    # the end ring flattened on the wall, 0.1 h below its neighbour: reversed, but by far less than a
    # ring spacing in all
    z = S * 0.97
    z[LAT.ring == 0] = 0.97 * H * 1.1
    assert modes_of(shell(z=z)).n_sagging == 0
