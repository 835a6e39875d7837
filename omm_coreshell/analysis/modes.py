"""Which modes are on the shell: smooth, groove, bend, spiral, ladder, diamond, wrinkle, sagging.

Everything is read in the shell's lattice (material) coordinates (shape.py):
ring j at reference height ``s_j = j h`` and bead azimuth ``phi_ref``, so a
pattern keeps its wavenumbers however the shell is squeezed, and a fold does
not smear it.  Lengths in sigma, wavenumbers k in 1/sigma of reference length,
m the azimuthal number.  The thresholds are the fields of :class:`ModeCriteria`;
docs/analysis.md says the same with examples.  Per frame:

1. **Folds (sagging).**  The ring-mean height ``zbar_j`` of an unfolded shell
   grows with j.  A sagging is the shell turned back over itself: a run of
   ring intervals with ``zbar_{j+1} - zbar_j < -sag_step h`` (runs less than
   two rings apart merge).  Each run is one sagging (an S-shaped fold has one
   reversed layer), so two runs give ``n_sagging = 2``.  Its extent is the z
   range of the reversed layer and its two turns; its amplitude the overlap
   length.  Using the ring *mean* makes it axisymmetric by construction: a
   crease that folds a few columns does not reverse the mean.
   ``sag_step = 0.05``: the thermal noise of a ring mean is far below 5% of h,
   and a real fold reverses by about a whole ring spacing.  A run counts only
   if the ring mean falls back by ``sag_overlap = 1`` h or more in all (the
   shell turned back over itself by at least one ring): the end ring of a
   thick shell pressed flat on a wall tucks under its neighbour by 0.05-0.1 h,
   which is no fold.

1b. **The whole shell bent sideways (bend, spiral).**  A thick shell first
   buckles as a column: it bends sideways onto the core, an outward bulge on
   one side along much of its length, longer than any window.  Its trace is
   the m = 1 part of each ring, ``c_j = 2 mean_i (r_ji - rbar_j) exp(i
   phi_ji)`` (phi the actual azimuth), averaged along the shell with a Hann
   weight over a window's length (crooked rings have an m = 1 part that
   changes sign every half period; it averages out): |c_j| the ring's
   sideways offset, arg c_j the azimuth of the bulge.  A bulge is there when
   the largest |c_j| (folds left out) is ``>= a_min`` (the unbuckled frames
   of the thick runs of docs/results.md read 0.008 sigma at most) and the
   rings within ``envelope_fraction`` of it span at least two windows (a
   circumference: longer than any pattern the windows see; a short shell
   pushed off its axis by diamonds on one side is no bend).  Its
   winding is the change of arg c_j along those rings (a weighted line per
   connected stretch, so a node, where the phase jumps by pi, adds nothing):
   ``>= wind_min = pi/2`` (the bulge's crest crosses a quarter of the
   circumference on the unrolled map) makes it a **spiral** of m = 1 whose
   handedness is the sign; less, a **bend** (the whole shell bent sideways,
   not one of the study's modes).  Its whole shape is then taken out of the
   residual (the same Hann mean along s of every bead column: m = 1 and the
   harmonics of a shell flattened onto the core on one side), and m = 1 left
   out of the windows' spectra, for the steps below (a bulge crossed by rings
   reads there as a lattice of both handednesses, a "diamond", and its slow
   change along s as long-wave m = 2, 3).

2. **Windows.**  The rest runs in axial windows of ``window`` rings (default
   ``max(12, round(pi R0 / h))``, half a circumference), a quarter window
   apart; the rings of a fold (with two rings' margin) are left out.  In each
   window the non-axisymmetric residual ``f = r - rbar_j`` is transformed in
   the exact lattice phases,
   ``W(k, m) = sum_j hann_j sum_i f_ji exp(-i (m phi_ref_ji + k s_j))``
   (m = 0 .. N/2 - 1, k on a 2x zero-padded axis), amplitude per bin
   ``A = 2 |W| / (N sum hann)``.  A helix rising with dphi/ds > 0,
   ``cos(m phi - k s)`` with k, m > 0, sits at k < 0: handedness "+" (the
   lattice's HELIX_PLUS direction).  The ring-mean profile ``rbar_j``
   (linear trend removed) gives the axisymmetric spectrum A0(k).
3. **Amplitudes.**  Only bins above ``noise_factor = 6`` times the window's
   median bin amplitude count (white noise: the largest of ~1000 noise bins
   is about 3.5 medians).  A band's amplitude is
   ``sqrt(sum_band A^2 / kappa)``, kappa the Parseval factor of the window,
   so a pattern ``a cos(...)`` gives a, and any pattern gives sqrt(2) times its
   rms: narrow ridges read lower than their height.
4. **Bands.**  Long waves: ``|k| >= 2 pi / (window h)`` (at least one period
   in the window, so a handedness means something), m >= 1 and wavelength
   ``2 pi / sqrt(k^2 + (m/R0)^2) >= lambda_cut``.  Short waves (the wrinkle
   band) are below lambda_cut, where ``lambda_cut = lambda_wrinkle = 5 a0``,
   or half the wavelength of the strongest long wave if that is shorter
   (small shells, whose diamonds are only a few sigma across).  Harmonics and
   combination tones of the strongest peak of each handedness and of the
   rings (``sum a_i p_i``, ``sum |a_i| <= 6``, within the window's main lobe
   plus half a bin per order) are left out of the short band, so the creases
   of sharp diamonds or narrow ridges are not read as wrinkles.
5. **Per window**, with A+ and A- the long-wave amplitudes of each handedness:

   - a long-wave pattern is there when ``hypot(A+, A-) >= a_min = 0.1 sigma``
     (a tenth of a bead spacing: ten times the thermal roughness at
     T* = 0.01, and what a person sees in the pictures);
   - diamond: ``min/max(A+, A-) >= handed_ratio = 0.35`` (a Yoshimura lattice
     ``cos(m phi) cos(k s)`` has 1; a noisy one-handed spiral stays near 0);
   - spiral: below that ratio (one handedness);
   - rings: A0 in the long band ``>= a_min`` and *periodic*, the peak (both
     signs of k, main lobe) holding ``>= ring_concentration = 0.4`` of the
     profile's spectral power (a single dip spreads over all k, a train of
     rings does not);
   - ladder: a spiral with rings (the rungs), or rings across a whole-shell
     bulge (bend or spiral: its two edges are the rails);  rings without a
     spiral are short axisymmetric waves, **wrinkle**, when the shell's
     thickness t is given and their wavelength is at most ``rings_short = 2``
     times the shell's shortest buckling wavelength ``2 pi sqrt(R0 t) /
     (12 (1 - nu^2))^(1/4)`` (nu = 1/3; the axisymmetric rings of a thick
     shell come at about that wavelength); otherwise (longer, or t unknown)
     circumferential grooves, reported as groove;
   - wrinkle: short-wave amplitude ``>= a_wrinkle = 0.05 sigma`` (wrinkles are
     small by definition; half of a_min, still 5 times the thermal roughness).
6. **End groove.**  An axisymmetric inward dip near an end: within
   ``end_zone = 8 a0`` (reference length) of an end ring the ring-mean radius
   falls ``>= groove_depth = 0.15 sigma`` below the median of the rings just
   beyond (``end_zone`` to ``2 end_zone`` from the end), at a ring whose
   non-axisymmetric rms (the bulge's long-wave part left out) is below half
   the dip or, on a shell with a whole-shell bulge, ``groove_cover = 3/4`` of
   its beads lie the groove depth or more inward of the rings beyond (a band inward around most of the
   circumference: a sinusoid puts half of the ring inward), and not as a
   trough of a periodic ring train (unless deeper than twice the train's
   amplitude: a trough of a train of amplitude a lies about a below the
   train's mean).  (An outward axisymmetric bulge is the onset of a
   sagging and is reported when it folds.)
7. **Smooth.**  None of the above.

A long-wave mode's axial extent (z_lo, z_hi) spans the rings, inside the
central halves of the windows that found it (the first and last window reach
the ends), whose envelope ``sqrt(2) std_i(f_ji)`` (3-ring mean) is at least
``envelope_fraction = 0.3`` of its largest there; wrinkle and rings keep the
windows' extent; a sagging's is its fold(s), a groove's its dip.  ``fraction``
is the share of rings in the region.  Modes may coexist: the result is a set.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.lattice import ShellLattice
from .shape import lattice_coordinates, material_axial
from .spectra import combination_tones, lattice_phases, parseval_factor, profile_spectrum, window_spectrum

__all__ = [
    "MODES",
    "ModeCriteria",
    "FrameModes",
    "detect_modes",
    "find_folds",
    "shortest_wavelength",
]

#: Every mode name, in the order they are reported.
MODES = ("smooth", "groove", "bend", "spiral", "ladder", "diamond", "wrinkle", "sagging")


@dataclass(frozen=True)
class ModeCriteria:
    """The thresholds of the classification (see the module docstring for why).

    Parameters
    ----------
    a_min : float, default 0.1
        Long-wave amplitude (sqrt(2) rms) for a long-wave pattern, in sigma.
    a_wrinkle : float, default 0.05
        Short-wave amplitude (sqrt(2) rms) for a wrinkle, in sigma.
    noise_factor : float, default 6.0
        Bins count when above this times the window's median spectral amplitude.
    lambda_wrinkle : float, default 5.0
        Short waves are below this wavelength, in sigma.
    handed_ratio : float, default 0.35
        Weaker/stronger handedness: diamond above, spiral below.
    ring_concentration : float, default 0.4
        Fraction of the axisymmetric spectral power in the peak for periodic rings.
    groove_depth : float, default 0.15
        Depth of an end groove, in sigma.
    end_zone : float, default 8.0
        Reach of an end groove from an end ring, in sigma of reference length.
    sag_step : float, default 0.05
        Reversed ring-mean step of a fold, in units of h.
    sag_overlap : float, default 1.0
        A fold's total fall of the ring mean, in units of h.
    wind_min : float, default pi/2
        Winding (radians) from which a whole-shell bulge is a spiral rather than a bend.
    rings_short : float, default 2.0
        Rings without a spiral whose wavelength is at most this times the shell's shortest buckling
        wavelength are wrinkles (when t is known), not grooves.
    groove_cover : float, default 0.75
        On a shell with a whole-shell bulge, an end dip is axisymmetric also when this share of its
        ring's beads lies at least the groove depth inward of the rings beyond (a groove pressed
        onto the core beside the bulge; without a bulge a ring of deep dimples would pass).
    envelope_fraction : float, default 0.3
        Rings of a long-wave mode: envelope >= this times its largest.
    window : int, optional
        Rings per window (default max(12, round(pi R0 / h))).
    """

    a_min: float = 0.1  # sigma, long-wave amplitude (sqrt(2) rms)
    a_wrinkle: float = 0.05  # sigma, short-wave amplitude (sqrt(2) rms)
    noise_factor: float = 6.0  # times the median spectral amplitude
    lambda_wrinkle: float = 5.0  # sigma, short waves are below this wavelength
    handed_ratio: float = 0.35  # weaker/stronger handedness: diamond above, spiral below
    ring_concentration: float = 0.4  # fraction of axisymmetric spectral power in the peak
    groove_depth: float = 0.15  # sigma
    end_zone: float = 8.0  # sigma of reference length from an end ring
    sag_step: float = 0.05  # reversed ring-mean step, in units of h
    sag_overlap: float = 1.0  # a fold's total fall of the ring mean, in units of h
    wind_min: float = float(np.pi / 2)  # radians: a whole-shell bulge winding this much is a spiral
    rings_short: float = 2.0  # rings without a spiral at most this times the shortest wavelength: wrinkle
    groove_cover: float = 0.75  # or: this share of the groove's ring lies inward of the rings beyond
    envelope_fraction: float = 0.3  # rings of a long-wave mode: envelope >= this times its largest
    window: int | None = None  # rings per window (default max(12, round(pi R0 / h)))


@dataclass
class FrameModes:
    """The modes of one frame.

    Parameters
    ----------
    modes : frozenset of str
        Names from MODES.
    n_sagging : int
        Number of folds.
    regions : dict
        Mode -> (z_lo, z_hi) in sigma (lab z).
    amplitude : dict, default {}
        Mode -> amplitude in sigma (sagging: overlap length).
    wavenumbers : dict, default {}
        Mode -> dict (k in 1/sigma of reference length, m the azimuthal number; for diamond both
        helices).
    folds : list of tuple (float, float), default []
        (z_lo, z_hi) in sigma per sagging.
    masks : dict, default {}
        Mode -> bead mask, shape=(n_beads,), the beads in the mode's region (for region energies).
    windows : list of dict, default []
        Per-window diagnostics.
    fraction : dict, default {}
        Mode -> fraction of the rings in its region.
    bulge : dict or None, default None
        The whole-shell m = 1 bulge: amplitude (sigma, the largest sideways offset), winding
        (radians, signed: + where the bulge's azimuth grows with s), rings (bool per ring, its
        extent), offset (|c_j| per ring, sigma); None without one.
    """

    modes: frozenset
    n_sagging: int
    regions: dict
    amplitude: dict = field(default_factory=dict)
    wavenumbers: dict = field(default_factory=dict)
    folds: list = field(default_factory=list)
    masks: dict = field(default_factory=dict)
    windows: list = field(default_factory=list)
    fraction: dict = field(default_factory=dict)
    bulge: dict | None = None

    def label(self) -> str:
        """The modes ';'-separated, in MODES order.

        Returns
        -------
        str
            E.g. "spiral;wrinkle"; "" when the set is empty.
        """
        return ";".join(m for m in MODES if m in self.modes)


# ---------------------------------------------------------------------------
# Folds
# ---------------------------------------------------------------------------


def find_folds(zbar: np.ndarray, h: float, sag_step: float = 0.05) -> list[tuple[int, int]]:
    """Reversed runs of the ring-mean height.

    Parameters
    ----------
    zbar : ndarray, shape (M,)
        Ring-mean height, in sigma.
    h : float
        Ring spacing, in sigma.
    sag_step : float, default 0.05
        A reversed interval falls by more than ``sag_step h``.

    Returns
    -------
    list of tuple (int, int)
        (ja, jb) per run: ring intervals ja..jb-1 (interval j joins ring j and j+1) have
        ``zbar_{j+1} - zbar_j < -sag_step h``; runs separated by fewer than two rings are merged.
    """
    rev = np.diff(zbar) < -sag_step * h
    runs = []
    j = 0
    while j < len(rev):
        if rev[j]:
            k = j
            while k < len(rev) and rev[k]:
                k += 1
            if runs and j - runs[-1][1] < 2:
                runs[-1] = (runs[-1][0], k)
            else:
                runs.append((j, k))
            j = k
        else:
            j += 1
    return runs


# ---------------------------------------------------------------------------
# Steps 2-5 in one window
# ---------------------------------------------------------------------------


class _WindowSpectrum:
    """Steps 2 and 3 in one window: its spectra (spectra.py), the noise floor, the bins that count
    and a band's amplitude.  res: shape=(W, N) (r minus ring mean); rbar: shape=(W,)."""

    def __init__(self, res, rbar, phase, h, R0, noise_factor):
        self.R0 = R0
        self.k, self.A = k, A = window_spectrum(res, phase, h)
        self.m = m = np.arange(A.shape[1])
        self.dk = abs(k[1] - k[0])
        self.kmin = 2 * np.pi / (res.shape[0] * h)  # one period in the window
        self.kappa = parseval_factor(res.shape[0])
        q = np.sqrt(k[:, None] ** 2 + (m[None, :] / R0) ** 2)
        self.lam = 2 * np.pi / np.where(q > 0, q, 1e-12)
        self.floor = float(np.median(A[:, 1:]))
        self.sig = A >= noise_factor * self.floor
        # the ring-mean profile (same noise floor: both are normalised per bead)
        self.k0, self.A0 = k0, A0 = profile_spectrum(rbar, h)
        self.lam0 = 2 * np.pi / np.where(k0 != 0, np.abs(k0), 1e-12)
        self.sig0 = A0 >= noise_factor * self.floor

    def amplitude(self, mask) -> float:
        """sqrt(sum_band A^2 / kappa): a pattern a cos(...) gives a."""
        return float(np.sqrt((self.A[mask] ** 2).sum() / self.kappa))

    def peak(self, mask) -> tuple[float, int]:
        """(k, m) of the largest bin in mask (k signed)."""
        a = np.where(mask, self.A, 0.0)
        i = np.unravel_index(np.argmax(a), a.shape)
        return float(self.k[i[0]]), int(self.m[i[1]])


def _long_waves(sp: _WindowSpectrum, crit: ModeCriteria, m_min: int) -> tuple[dict, list]:
    """Steps 4 and 5 for the long waves: the long band of each handedness, its amplitudes and
    peaks, diamond or spiral.  Returns (the window's entries, the peaks (k, m) whose harmonics
    are left out of the short band)."""
    k, m, lam = sp.k, sp.m, sp.lam
    handed = sp.sig & (m[None, :] >= m_min) & (np.abs(k[:, None]) >= sp.kmin)
    # The wrinkle band starts below lambda_wrinkle, or below half the wavelength of the
    # strongest long wave if that is shorter (small shells, whose diamonds are short)
    lam_cut = crit.lambda_wrinkle
    first = handed & (lam >= lam_cut)
    if np.hypot(sp.amplitude(first & (k[:, None] < 0)), sp.amplitude(first & (k[:, None] > 0))) >= crit.a_min:
        pk, pm = sp.peak(first)
        lam_cut = min(lam_cut, 0.5 * 2 * np.pi / np.hypot(pk, pm / sp.R0))
    long_band = handed & (lam >= lam_cut)
    plus_band = long_band & (k[:, None] < 0)  # handedness "+" (dphi/ds > 0) sits at k < 0
    minus_band = long_band & (k[:, None] > 0)
    out = {"floor": sp.floor, "lambda_cut": float(lam_cut)}

    ap, am = sp.amplitude(plus_band), sp.amplitude(minus_band)
    kp, mp = sp.peak(plus_band)
    km, mm = sp.peak(minus_band)
    out.update(A_plus=ap, k_plus=abs(kp), m_plus=mp, A_minus=am, k_minus=abs(km), m_minus=mm)
    hi, lo = max(ap, am), min(ap, am)
    present = np.hypot(ap, am) >= crit.a_min
    out["diamond"] = bool(present and lo >= crit.handed_ratio * hi)
    out["spiral"] = bool(present and not out["diamond"])
    peaks = [
        (pk, pm) for amp, pk, pm in ((ap, kp, mp), (am, km, mm)) if amp > 0 and amp >= crit.handed_ratio * hi
    ]
    return out, peaks


def _periodic_rings(sp: _WindowSpectrum, crit: ModeCriteria, lam_cut: float) -> tuple[dict, float | None]:
    """Steps 4 and 5 for the axisymmetric part: periodic rings from the ring-mean profile.
    Returns (the window's entries, the signed k of their peak, or None without any)."""
    k0, A0 = sp.k0, sp.A0
    band0 = sp.sig0 & (np.abs(k0) >= sp.kmin) & (sp.lam0 >= lam_cut)
    i0 = int(np.argmax(np.where(band0, A0, 0.0)))
    power = A0**2
    near = np.abs(np.abs(k0) - abs(k0[i0])) <= 4 * abs(k0[1] - k0[0])
    conc = float(power[near].sum() / power.sum()) if power.sum() > 0 else 0.0
    a_rings = float(np.sqrt((A0[band0] ** 2).sum() / (2 * sp.kappa)))
    out = {"A_rings": a_rings, "k_rings": float(abs(k0[i0])), "rings_concentration": conc}
    out["rings"] = a_rings >= crit.a_min and conc >= crit.ring_concentration
    return out, (float(k0[i0]) if a_rings > 0 else None)


def _short_waves(sp: _WindowSpectrum, crit: ModeCriteria, lam_cut: float, peaks: list, m_min: int) -> dict:
    """Steps 4 and 5 for the short waves (wrinkles), without the harmonics and combination tones
    of the peaks (k, m)."""
    k, m, A, dk = sp.k, sp.m, sp.A, sp.dk
    k0, A0 = sp.k0, sp.A0
    short = sp.sig & (sp.lam < lam_cut) & (m[None, :] >= m_min)
    excl = np.zeros_like(short)
    combos = np.array(sorted(combination_tones(peaks[:3])), dtype=float).reshape(-1, 3)
    flip = combos[:, 1] < 0  # W(k, -m) is the conjugate of W(-k, m)
    combos[flip, :2] *= -1
    for mj in np.unique(combos[:, 1]).astype(int):
        if mj < A.shape[1]:
            c = combos[combos[:, 1] == mj]
            excl[:, mj] = (np.abs(k[:, None] - c[None, :, 0]) <= (4 + 0.5 * c[None, :, 2]) * dk).any(axis=1)
    aw = sp.amplitude(short & ~excl)
    kw, mw = sp.peak(short & ~excl)
    short0 = sp.sig0 & (k0 != 0) & (sp.lam0 < lam_cut)
    c0 = combos[combos[:, 1] == 0]
    if len(c0):
        short0 &= ~(
            np.abs(np.abs(k0)[:, None] - np.abs(c0[None, :, 0])) <= (4 + 0.5 * c0[None, :, 2]) * dk
        ).any(axis=1)
    aw0 = float(np.sqrt((A0[short0] ** 2).sum() / (2 * sp.kappa)))
    if aw0 > aw:
        kw, mw = float(k0[short0][np.argmax(A0[short0])]), 0
    aw = float(np.hypot(aw, aw0))
    out = {"excluded_bins": int(excl.sum())}
    out.update(A_wrinkle=aw, k_wrinkle=abs(kw), m_wrinkle=mw)
    out["wrinkle"] = aw >= crit.a_wrinkle
    return out


def _analyze_window(res, rbar, phase, h, R0, crit: ModeCriteria, m_min: int = 1) -> dict:
    """Steps 2-5 in one window: res shape=(W, N) (r minus ring mean), rbar shape=(W,);
    m_min: the smallest m of the long-wave and short-wave bands (2 where a whole-shell bulge owns m = 1)."""
    sp = _WindowSpectrum(res, rbar, phase, h, R0, crit.noise_factor)
    out, peaks = _long_waves(sp, crit, m_min)
    rings, k_rings = _periodic_rings(sp, crit, out["lambda_cut"])
    out.update(rings)
    if k_rings is not None:
        peaks.append((k_rings, 0))
    out.update(_short_waves(sp, crit, out["lambda_cut"], peaks, m_min))
    return out


# ---------------------------------------------------------------------------
# The classifier
# ---------------------------------------------------------------------------


@dataclass
class _Found:
    """The modes found in a frame so far, with the fields :class:`FrameModes` reports per mode."""

    modes: set = field(default_factory=set)
    regions: dict = field(default_factory=dict)
    amplitude: dict = field(default_factory=dict)
    wavenumbers: dict = field(default_factory=dict)
    masks: dict = field(default_factory=dict)
    fraction: dict = field(default_factory=dict)


def _sagging(zbar, z, lattice: ShellLattice, crit: ModeCriteria, found: _Found):
    """Step 1: the folds.  Returns (folds: (z_lo, z_hi) per sagging, folded: bool per ring, the
    rings left out of the windows)."""
    h, M = lattice.ring_spacing, lattice.n_rings
    folds_idx = [
        (ja, jb)
        for ja, jb in find_folds(zbar, h, crit.sag_step)
        if zbar[ja] - zbar[jb] >= crit.sag_overlap * h
    ]
    folded = np.zeros(M, bool)
    folds = []
    fold_mask = np.zeros(lattice.n_beads, bool)
    for ja, jb in folds_idx:
        lo_j, hi_j = max(ja - 1, 0), min(jb + 1, M - 1)
        zl, zh = float(zbar[lo_j : hi_j + 1].min()), float(zbar[lo_j : hi_j + 1].max())
        folds.append((zl, zh))
        inside = (zbar >= zl - 0.5) & (zbar <= zh + 0.5)
        inside[max(ja - 2, 0) : min(jb + 3, M)] = True
        folded |= inside
        bz = z.reshape(-1)
        fold_mask |= (bz >= zl) & (bz <= zh)
    if folds:
        found.modes.add("sagging")
        found.regions["sagging"] = (min(f[0] for f in folds), max(f[1] for f in folds))
        found.amplitude["sagging"] = float(sum(f[1] - f[0] for f in folds))
        found.masks["sagging"] = fold_mask
        found.fraction["sagging"] = float(np.unique(lattice.ring[fold_mask]).size / M)
    return folds, folded


def _window_starts(M: int, W: int) -> list[int]:
    """Step 2: the first ring of each window, a quarter window apart, the last one at the end."""
    starts = list(range(0, max(M - W, 0) + 1, max(W // 4, 1)))
    if starts[-1] != M - W:
        starts.append(M - W)
    return starts


def _window_rings(j0: int, W: int, folded) -> np.ndarray | None:
    """Step 2: the rings of the window at j0 less the folds', or None if too few are left."""
    rings = np.arange(j0, j0 + W)
    keep = ~folded[rings]
    if keep.sum() < max(8, W // 2):
        return None
    # the fold's rings are left out; a gap in the window would bias the transform, so use
    # the longest unfolded stretch when a fold cuts the window
    if not keep.all():
        edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(int), [0]])))
        runs = list(zip(edges[::2], edges[1::2]))
        a, b = max(runs, key=lambda t: t[1] - t[0])
        if b - a < max(8, W // 2):
            return None
        rings = rings[a:b]
    return rings


def _window_votes(info: dict, on_bulge: bool, R0: float, t: float | None, crit: ModeCriteria) -> list:
    """Step 5: what one window found, as (name, amplitude) pairs.  Besides the modes, "rungs" are
    rings across the whole-shell bulge and "rings_short" rings without a spiral at about the shell's
    shortest wavelength (both resolved in :func:`_whole_shell_modes`)."""
    votes = []
    if info["diamond"]:
        votes.append(("diamond", float(np.hypot(info["A_plus"], info["A_minus"]))))
    if info["spiral"] and info["rings"]:
        votes.append(("ladder", max(info["A_plus"], info["A_minus"])))
    elif info["spiral"]:
        votes.append(("spiral", max(info["A_plus"], info["A_minus"])))
    elif info["rings"] and on_bulge:
        votes.append(("rungs", info["A_rings"]))
    elif info["rings"] and not info["diamond"]:
        lam_rings = 2 * np.pi / max(info["k_rings"], 1e-12)
        if t is not None and lam_rings <= crit.rings_short * shortest_wavelength(R0, t):
            votes.append(("rings_short", info["A_rings"]))
        else:
            votes.append(("groove", info["A_rings"]))
    if info["wrinkle"]:
        votes.append(("wrinkle", info["A_wrinkle"]))
    return votes


def _windows(res, rbar, zbar, phase, folded, bulge, W: int, h: float, R0: float, t, crit: ModeCriteria):
    """Steps 2-5 along the shell.  Returns (the windows' diagnostics, name -> list of (window,
    amplitude) of the windows that found it)."""
    M = len(zbar)
    m_min = 2 if bulge is not None else 1
    starts = _window_starts(M, W)
    windows = []
    found: dict[str, list] = {}
    for j0 in starts:
        rings = _window_rings(j0, W, folded)
        if rings is None:
            continue
        info = _analyze_window(res[rings], rbar[rings], phase[rings], h, R0, crit, m_min)
        core_lo = rings[0] if j0 == starts[0] else rings[0] + len(rings) // 4
        core_hi = rings[-1] if j0 == starts[-1] else rings[0] + (3 * len(rings)) // 4
        info.update(
            j_lo=int(rings[0]),
            j_hi=int(rings[-1]),
            z_lo=float(zbar[core_lo : core_hi + 1].min()),
            z_hi=float(zbar[core_lo : core_hi + 1].max()),
            core=(int(core_lo), int(core_hi)),
        )
        windows.append(info)
        # rings across the bulge are its rungs: at least half of the window's core on the bulge
        on_bulge = bulge is not None and bool(bulge["rings"][core_lo : core_hi + 1].mean() >= 0.5)
        info["on_bulge"] = on_bulge
        for name, a in _window_votes(info, on_bulge, R0, t, crit):
            found.setdefault(name, []).append((info, a))
    return windows, found


def _whole_shell_modes(bulge, votes: dict, zbar, s, lattice: ShellLattice, crit: ModeCriteria, found: _Found):
    """Step 1b's mode, with the windows' votes: the whole-shell bulge is a spiral or a bend, a ladder
    where rings cross it (its edges the rails); rings without a spiral at about the shell's shortest
    wavelength are axisymmetric wrinkles.  Takes "rungs" and "rings_short" out of ``votes``."""
    if bulge is not None:
        rungs = votes.pop("rungs", [])
        name = "ladder" if rungs else ("spiral" if abs(bulge["winding"]) >= crit.wind_min else "bend")
        found.modes.add(name)
        ring_in = bulge["rings"].copy()
        for i, _ in rungs:
            ring_in[i["core"][0] : i["core"][1] + 1] = True
        found.regions[name] = (float(zbar[ring_in].min()), float(zbar[ring_in].max()))
        found.fraction[name] = float(ring_in.mean())
        found.masks[name] = ring_in[lattice.ring]
        found.amplitude[name] = bulge["amplitude"]
        span = float(np.ptp(s[bulge["rings"]])) or lattice.ring_spacing
        wn = {"k": abs(bulge["winding"]) / span, "m": 1, "hand": "+" if bulge["winding"] >= 0 else "-"}
        wn["winding"] = bulge["winding"]
        if rungs:
            wn["k_rungs"] = max(rungs, key=lambda t_: t_[1])[0]["k_rings"]
        found.wavenumbers[name] = wn
    short_rings = votes.pop("rings_short", [])
    if short_rings:
        votes.setdefault("wrinkle", []).extend(short_rings)


def _window_wavenumbers(mode: str, best: dict) -> dict | None:
    """Step 5: a window mode's wavenumbers, from the window that found it strongest."""
    if mode in ("spiral", "ladder"):
        plus = best["A_plus"] >= best["A_minus"]
        wn = {
            "k": best["k_plus" if plus else "k_minus"],
            "m": best["m_plus" if plus else "m_minus"],
            "hand": "+" if plus else "-",
        }
        if mode == "ladder":
            wn["k_rungs"] = best["k_rings"]
        return wn
    if mode == "diamond":
        return {
            "k_plus": best["k_plus"],
            "m_plus": best["m_plus"],
            "k_minus": best["k_minus"],
            "m_minus": best["m_minus"],
        }
    if mode == "wrinkle":
        if best.get("wrinkle"):
            return {"k": best["k_wrinkle"], "m": best["m_wrinkle"]}
        return {"k": best["k_rings"], "m": 0}  # axisymmetric rings at the shell's shortest wavelength
    if mode == "groove":
        return {"k": best["k_rings"], "m": 0}
    return None


def _window_modes(votes: dict, env, folded, zbar, lattice: ShellLattice, crit: ModeCriteria, found: _Found):
    """Step 5 along the shell: each mode the windows found, its amplitude (the strongest window's),
    extent (the windows' central halves; a long-wave mode's narrowed to its envelope) and
    wavenumbers."""
    M = lattice.n_rings
    for mode, hits in votes.items():
        found.modes.add(mode)
        best, a = max(hits, key=lambda t: t[1])
        found.amplitude[mode] = float(a)
        ring_in = np.zeros(M, bool)
        for i, _ in hits:
            ring_in[i["core"][0] : i["core"][1] + 1] = True
        if mode in ("spiral", "diamond", "ladder"):
            # narrow the windows to the rings whose envelope reaches envelope_fraction of the
            # largest in them (the windows are half a circumference long, patterns may be shorter)
            strong = ring_in & (env >= crit.envelope_fraction * env[ring_in].max()) & ~folded
            if strong.any():
                ring_in = strong
        found.regions[mode] = (float(zbar[ring_in].min()), float(zbar[ring_in].max()))
        found.fraction[mode] = float(ring_in.mean())
        found.masks[mode] = ring_in[lattice.ring]
        wn = _window_wavenumbers(mode, best)
        if wn is not None:
            found.wavenumbers[mode] = wn


def _end_grooves(res, rbar, zbar, s, folded, bulge, windows, lattice: ShellLattice, crit, found: _Found):
    """Step 6: an inward, axisymmetric dip near an end, measured from the rings just beyond it."""
    M = lattice.n_rings
    ring_of_bead = lattice.ring
    unfolded = ~folded
    if unfolded.sum() < 4:
        return
    nonax = res.std(axis=1)
    for end in (0, M - 1):
        dist = np.abs(s - s[end])
        zone = unfolded & (dist <= crit.end_zone)
        beyond = unfolded & (dist > crit.end_zone) & (dist <= 2 * crit.end_zone)
        if not zone.any():
            continue
        # a trough of a periodic ring train (ladder rungs, circumferential grooves) is not an end
        # groove, unless deeper than twice the train's amplitude
        train = max(
            (w["A_rings"] for w in windows if w["rings"] and w["j_lo"] <= end <= w["j_hi"]), default=0.0
        )
        base = float(np.median(rbar[beyond])) if beyond.sum() >= 3 else float(np.median(rbar[unfolded]))
        dev = rbar - base
        j = np.flatnonzero(zone)[np.argmin(dev[zone])]
        deep = -dev[j] >= max(crit.groove_depth, 2.0 * train)
        # measured on the ring less the bulge's shape (a groove on a shell bent sideways)
        cover = float((rbar[j] + res[j] <= base - crit.groove_depth).mean())
        beside_bulge = bulge is not None and cover >= crit.groove_cover
        if not (deep and (nonax[j] < 0.5 * abs(dev[j]) or beside_bulge)):
            continue
        sig = dev <= 0.5 * dev[j]
        # the connected stretch of rings around j that dips by at least half as much
        a = j
        while a > 0 and sig[a - 1] and zone[a - 1]:
            a -= 1
        b = j
        while b < M - 1 and sig[b + 1] and zone[b + 1]:
            b += 1
        zl, zh = float(zbar[a : b + 1].min()), float(zbar[a : b + 1].max())
        ring_in = np.zeros(M, bool)
        ring_in[a : b + 1] = True
        if "groove" in found.modes:
            zl, zh = min(zl, found.regions["groove"][0]), max(zh, found.regions["groove"][1])
            found.masks["groove"] = found.masks["groove"] | ring_in[ring_of_bead]
        else:
            found.masks["groove"] = ring_in[ring_of_bead]
        found.modes.add("groove")
        found.regions["groove"] = (zl, zh)
        found.fraction["groove"] = float(np.unique(ring_of_bead[found.masks["groove"]]).size / M)
        found.amplitude["groove"] = max(found.amplitude.get("groove", 0.0), float(abs(dev[j])))
        found.wavenumbers.setdefault("groove", {"k": 0.0, "m": 0})


def detect_modes(
    positions: np.ndarray,
    lattice: ShellLattice,
    R0: float,
    R_in: float | None = None,
    criteria: ModeCriteria | None = None,
    t: float | None = None,
) -> FrameModes:
    """Classify one frame.

    See the module docstring for the criteria; each of its numbered steps is a function here.

    Parameters
    ----------
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    lattice : ShellLattice
        The shell's lattice.
    R0 : float
        Built radius, in sigma.
    R_in : float, optional
        The core radius in sigma, or None for a shell without a core (the axis is then each frame's
        centroid; with a core it is the z axis).
    criteria : ModeCriteria, optional
        The thresholds; default ``ModeCriteria()``.
    t : float, optional
        The shell's thickness in sigma: it sets the shortest buckling wavelength
        (:func:`shortest_wavelength`), at about which rings without a spiral are wrinkles; without
        it such rings are grooves.

    Returns
    -------
    FrameModes
        The modes of the frame ("smooth" when none of the others is found).
    """
    crit = criteria or ModeCriteria()
    h = lattice.ring_spacing
    M = lattice.n_rings
    sh = lattice_coordinates(positions, lattice, center=(0.0, 0.0) if R_in is not None else "centroid")
    r, z = sh.r, sh.z
    zbar, rbar = z.mean(axis=1), r.mean(axis=1)
    res = r - rbar[:, None]
    s = material_axial(lattice)
    found = _Found()

    folds, folded = _sagging(zbar, z, lattice, crit, found)  # 1
    W = min(crit.window or max(12, int(round(np.pi * R0 / h))), M)
    bulge = _whole_shell_bulge(res, sh.phi, s, folded, W, crit)  # 1b
    if bulge is not None:
        # the bulge's whole shape (m = 1 and the harmonics of a shell flattened on the core on one
        # side) varies over more than a window: its long-wave part, the same Hann mean along s of
        # every column, is taken out, and m = 1 (crooked rungs) left out of the windows
        res = res - _along_shell_mean(np.where(folded[:, None], 0.0, res), folded, W)
    phase = lattice_phases(lattice)
    windows, votes = _windows(res, rbar, zbar, phase, folded, bulge, W, h, R0, t, crit)  # 2-5
    # per-ring envelope of the non-axisymmetric part, sqrt(2) rms over the ring, smoothed over 3 rings
    env = np.sqrt(2.0) * res.std(axis=1)
    env = np.convolve(np.pad(env, 1, mode="edge"), np.ones(3) / 3, mode="valid")
    _whole_shell_modes(bulge, votes, zbar, s, lattice, crit, found)
    _window_modes(votes, env, folded, zbar, lattice, crit, found)
    _end_grooves(res, rbar, zbar, s, folded, bulge, windows, lattice, crit, found)  # 6
    if not found.modes:  # 7
        found.modes.add("smooth")
        found.regions["smooth"] = (float(zbar.min()), float(zbar.max()))
        found.amplitude["smooth"] = float(np.sqrt(2.0) * res.std())
        found.masks["smooth"] = np.ones(lattice.n_beads, bool)
        found.fraction["smooth"] = 1.0
    return FrameModes(
        modes=frozenset(found.modes),
        n_sagging=len(folds),
        regions=found.regions,
        amplitude=found.amplitude,
        wavenumbers=found.wavenumbers,
        folds=folds,
        masks=found.masks,
        windows=windows,
        fraction=found.fraction,
        bulge=None if bulge is None else {k: v for k, v in bulge.items() if k != "c"},
    )


def shortest_wavelength(R0: float, t: float, nu: float = 1.0 / 3.0) -> float:
    """The shortest (axisymmetric, classical) buckling wavelength of a cylinder.

    ``2 pi sqrt(R0 t) / (12 (1 - nu^2))^(1/4)`` (docs/model.md; nu = 1/3 for the triangular lattice).

    Parameters
    ----------
    R0 : float
        Radius, in sigma.
    t : float
        Thickness, in sigma.
    nu : float, default 1/3
        Poisson's ratio.

    Returns
    -------
    float
        The wavelength, in sigma.
    """
    return float(2 * np.pi * np.sqrt(R0 * t) / (12 * (1 - nu**2)) ** 0.25)


def _along_shell_mean(values, folded, W: int):
    """A Hann-weighted mean over W rings along the shell of values (shape=(M,) or (M, N)), the rings
    of folds (bool, shape=(M,)) given no weight."""
    hann = np.hanning(W + 2)[1:-1]
    weight = np.convolve((~folded).astype(float), hann, mode="same")
    weight = np.where(weight > 0, weight, 1.0)
    if values.ndim == 1:
        return np.convolve(values, hann, mode="same") / weight
    out = np.empty_like(values)
    for i in range(values.shape[1]):
        out[:, i] = np.convolve(values[:, i], hann, mode="same") / weight
    return out


def _whole_shell_bulge(res, phi, s, folded, W, crit: ModeCriteria) -> dict | None:
    """The m = 1 part of each ring and whether it is a whole-shell bulge (step 1b of the module
    docstring).  res, phi: shape=(M, N) (r minus ring mean, actual azimuth); s: shape=(M,);
    folded: bool per ring.  Returns None, or a dict: c (complex per ring, sigma), offset (|c| per
    ring, 3-ring mean), amplitude, rings (its extent), winding (radians)."""
    raw = 2 * (res * np.exp(1j * phi)).mean(axis=1)
    # the long-wave part: a Hann-weighted mean over a window (W rings), so that crooked rings, whose
    # m = 1 part changes sign every half ring period, average out and a bulge longer than W stays
    c = _along_shell_mean(np.where(folded, 0.0, raw), folded, W)
    e = np.abs(c)
    emax = float(e.max()) if e.size else 0.0
    if emax < crit.a_min:
        return None
    ring_in = e >= crit.envelope_fraction * emax
    if ring_in.sum() < 2 * W:  # longer than a circumference: the windows see patterns up to W rings
        return None
    # winding: per connected stretch, a line through the unwrapped phase weighted by |c|^2
    winding = 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ring_in.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < 3:
            continue
        psi = np.unwrap(np.angle(c[a:b]))
        slope = np.polyfit(s[a:b], psi, 1, w=e[a:b])[0]
        winding += float(slope * (s[b - 1] - s[a]))
    return {"c": c, "offset": e, "amplitude": emax, "rings": ring_in, "winding": winding}
