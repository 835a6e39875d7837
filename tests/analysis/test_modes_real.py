"""Mode detection on real frames of thick shells at the study's proportions (R0/t = 8.7,
gap/t = 0.87), each checked against what a person sees in its pictures (docs/results.md, "Thick
shells at the study's proportions", where the same frames are shown).

tests/data/thick_frames.npz holds positions rounded to 0.01 sigma (int16, x 100) of

- ``small_*``: R0 = 6, t = 0.69, R_in = 5.4, L0 = 90 (3,990 beads), v = -0.2, dt = 5e-4, T* = 0.01;
- ``similar_*``: R0 = 10, t = 1.15, R_in = 9, L0 = 150 (10,962 beads), v = -0.1, the study's thick
  response shell at half size;
- ``slow_*``: the small shell at v = -0.1;

with ``<key>_meta`` = (n_per_ring, n_rings, R0, R_in, t, L/L0).  Rounding adds 0.003 sigma rms, below
the thermal roughness; the labels are those of the unrounded frames.
"""

from pathlib import Path

import numpy as np
import pytest

from omm_coreshell.analysis.modes import detect_modes
from omm_coreshell.model.lattice import ShellLattice

DATA = np.load(Path(__file__).resolve().parents[1] / "data" / "thick_frames.npz")

#: frame -> (what a person sees, modes that must be reported, modes that must not be)
SEEN = {
    "small_014": (
        "the whole shell bent sideways (an S: outward at one end, the other way at the other), ends plain",
        {"bend"},
        {"diamond", "spiral", "groove", "sagging"},
    ),
    "small_019": (
        "an axisymmetric inward groove at each end; the bulge of the bent shell between them",
        {"groove", "bend"},
        {"diamond", "spiral", "sagging"},
    ),
    "small_031": (
        "staggered rows of inward dimples (m = 3) over the shell, grooves at the ends",
        {"diamond", "groove"},
        {"spiral", "ladder", "sagging"},
    ),
    "small_071": (
        "axisymmetric rings all along the shell, about 6 sigma apart (its shortest wavelength is 7.1)",
        {"wrinkle"},
        {"groove", "bend", "spiral", "ladder", "diamond", "sagging"},
    ),
    "small_093": (
        "a sagging at each end (overlapping folds), smooth between",
        {"sagging"},
        {"groove", "bend", "spiral", "ladder", "diamond", "wrinkle"},
    ),
    "slow_016": (
        "the bulge tilted: its crest runs from ~300 degrees at the bottom to ~90 at the top",
        {"spiral"},
        {"diamond", "sagging", "bend", "groove"},
    ),
    "slow_033": (
        "two parallel helical bands up the shell, rising to the right (one handedness); end grooves",
        {"spiral", "groove"},
        {"sagging", "ladder", "bend"},
    ),
    "similar_020": (
        "the whole shell bent sideways onto the core, no winding (the frame the issue found 'diamond')",
        {"bend"},
        {"diamond", "spiral", "sagging"},
    ),
    "similar_028": (
        "the bulge along the shell tilted like a helix (its crest turns by ~150 degrees end to end)",
        {"spiral"},
        {"diamond", "sagging", "bend"},
    ),
    "similar_057": (
        "the bulge crossed by a train of inward rings about 12 sigma apart (rails and rungs)",
        {"ladder"},
        {"sagging", "spiral", "bend"},
    ),
}


def frame(key):
    n, m, R0, R_in, t, L = DATA[key + "_meta"]
    lat = ShellLattice(n_per_ring=int(n), n_rings=int(m), R0=float(R0))
    return DATA[key] / 100.0, lat, float(R0), float(R_in), float(t)


@pytest.mark.parametrize("key", sorted(SEEN))
def test_what_a_person_sees(key):
    seen, required, forbidden = SEEN[key]
    x, lat, R0, R_in, t = frame(key)
    fm = detect_modes(x, lat, R0, R_in, t=t)
    assert required <= fm.modes, (key, seen, fm.label())
    assert not (forbidden & fm.modes), (key, seen, fm.label())


def test_the_helical_bands_are_an_m2_spiral_rising_to_the_right():
    x, lat, R0, R_in, t = frame("slow_033")
    wn = detect_modes(x, lat, R0, R_in, t=t).wavenumbers["spiral"]
    assert (wn["m"], wn["hand"]) == (2, "+")


def test_two_saggings_at_the_ends():
    x, lat, R0, R_in, t = frame("small_093")
    fm = detect_modes(x, lat, R0, R_in, t=t)
    assert fm.n_sagging == 2
    (lo1, hi1), (lo2, hi2) = fm.folds
    z = x[:, 2]
    assert lo1 - z.min() < 3 and z.max() - hi2 < 3  # one fold at each end


def test_the_spiral_winds_and_the_bend_does_not():
    """The bulge's winding: about +150 degrees over the tilted one, near 0 for the bent shell; its
    amplitude (the largest sideways offset) is what the rings' m = 1 part says."""
    x, lat, R0, R_in, t = frame("similar_028")
    spiral = detect_modes(x, lat, R0, R_in, t=t)
    # its crest, seen on the unrolled map, goes from ~340 degrees at the bottom through ~60 in the
    # middle to ~220 at the top: the azimuth grows with z, handedness "+"
    assert spiral.wavenumbers["spiral"]["m"] == 1 and spiral.wavenumbers["spiral"]["hand"] == "+"
    assert np.radians(100) <= spiral.bulge["winding"] <= np.radians(250)
    x, lat, R0, R_in, t = frame("similar_020")
    bend = detect_modes(x, lat, R0, R_in, t=t)
    assert abs(bend.bulge["winding"]) < 0.5
    # the offset of the end rings from the axis (their centroid) against the bulge's amplitude
    ring = lat.ring
    ends = [np.hypot(*x[ring == j, :2].mean(axis=0)) for j in (3, lat.n_rings - 4)]
    assert bend.amplitude["bend"] == pytest.approx(max(ends), rel=0.25)


def test_rings_without_t_are_grooves_as_before():
    """Without the thickness the analysis cannot tell short rings from grooves (the synthetic
    shells' rule): the same rings read as groove."""
    x, lat, R0, R_in, t = frame("small_071")
    assert "groove" in detect_modes(x, lat, R0, R_in).modes


def test_thermal_noise_of_the_bulge_is_far_below_its_threshold():
    """An unbent shell with the thermal roughness of these runs (0.005 sigma on every coordinate,
    above the 0.001-0.008 sigma measured on their unbuckled frames) has no bulge."""
    x, lat, R0, R_in, t = frame("small_014")
    n, m = lat.n_per_ring, lat.n_rings
    built = lat.positions()
    rng = np.random.default_rng(0)
    fm = detect_modes(built + rng.normal(0, 0.005, built.shape), lat, R0, R_in, t=t)
    assert fm.modes == {"smooth"} and fm.bulge is None
    assert (n, m) == (38, 105)
