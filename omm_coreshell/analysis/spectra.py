"""The spectra of the mode detection (analysis/modes.py, step 2 of its docstring).

Everything on the shell's lattice: ring j at reference height ``s_j = j h``, bead azimuth
``phi_ref``, wavenumbers k in 1/sigma of reference length and m the azimuthal number.

- :func:`lattice_phases`: ``exp(-i m phi_ref)`` per bead, the kernel of the transform;
- :func:`window_spectrum`: the 2-D amplitude spectrum of a field on W consecutive rings,
  Hann-weighted along the axis and zero-padded;
- :func:`profile_spectrum`: the spectrum of the ring-mean profile (the axisymmetric part);
- :func:`parseval_factor`: what a unit sinusoid puts into the squared amplitudes of all bins;
- :func:`combination_tones`: the harmonics and combination tones of a set of peaks.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..model.lattice import ShellLattice
from .shape import reference_azimuth

__all__ = ["lattice_phases", "window_spectrum", "profile_spectrum", "parseval_factor", "combination_tones"]


def lattice_phases(lattice: ShellLattice) -> np.ndarray:
    """exp(-i m phi_ref) of every bead, for m = 0 .. N//2 - 1 (cached for the last lattice shape).

    Parameters
    ----------
    lattice : ShellLattice
        The shell's lattice.

    Returns
    -------
    ndarray, shape (M, N, N//2)
        The phases, complex.
    """
    key = (lattice.n_per_ring, lattice.n_rings)
    if key not in _PHASES:
        m = np.arange(lattice.n_per_ring // 2)
        _PHASES.clear()
        _PHASES[key] = np.exp(-1j * reference_azimuth(lattice)[..., None] * m)
    return _PHASES[key]


_PHASES: dict = {}


def window_spectrum(f: np.ndarray, phase: np.ndarray, h: float, pad: int = 2):
    """Amplitude spectrum of a windowed field on the lattice.

    ``W(k, m) = sum_j hann_j sum_i f_ji exp(-i (m phi_ref_ji + k s_j))``, amplitude per bin
    ``A = 2 |W| / (N sum hann)``.

    Parameters
    ----------
    f : ndarray, shape (W, N)
        A real field on W consecutive rings.
    phase : ndarray, shape (W, N, n_m)
        exp(-i m phi_ref) from the lattice, for m = 0 .. N//2 - 1 (:func:`lattice_phases`).
    h : float
        Ring spacing, in sigma.
    pad : int, default 2
        Zero-padding factor along the axis (n_k = pad W).

    Returns
    -------
    k : ndarray, shape (n_k,)
        Axial wavenumbers, in 1/sigma (reference length), in FFT order.
    A : ndarray, shape (n_k, n_m)
        Amplitudes in the units of f, with ``A = 2 |W(k, m)| / (N sum hann)``.
    """
    W, N = f.shape
    win = np.hanning(W + 2)[1:-1]
    c = np.einsum("ji,jim->jm", f, phase)
    npad = pad * W
    F = np.fft.fft(win[:, None] * c, n=npad, axis=0)
    k = 2 * np.pi * np.fft.fftfreq(npad, d=h)
    return k, 2 * np.abs(F) / (N * win.sum())


def profile_spectrum(p: np.ndarray, h: float, pad: int = 2):
    """Amplitude spectrum of a ring profile, its linear trend removed, Hann-weighted.

    Parameters
    ----------
    p : ndarray, shape (W,)
        The profile (e.g. the ring-mean radius), in sigma.
    h : float
        Ring spacing, in sigma.
    pad : int, default 2
        Zero-padding factor (n_k = pad W).

    Returns
    -------
    k : ndarray, shape (n_k,)
        Axial wavenumbers, in 1/sigma, in FFT order.
    A : ndarray, shape (n_k,)
        Amplitudes, ``2 |F| / sum hann``, in the units of p.
    """
    W = len(p)
    j = np.arange(W)
    p = p - np.polyval(np.polyfit(j, p, 1), j)
    win = np.hanning(W + 2)[1:-1]
    F = np.fft.fft(win * p, n=pad * W)
    k = 2 * np.pi * np.fft.fftfreq(pad * W, d=h)
    return k, 2 * np.abs(F) / win.sum()


def parseval_factor(W: int, pad: int = 2) -> float:
    """Sum over bins of A^2 for a unit sinusoid: npad sum(hann^2) / (sum hann)^2 (Parseval).

    Parameters
    ----------
    W : int
        Rings in the window.
    pad : int, default 2
        Zero-padding factor.

    Returns
    -------
    float
        kappa: a band's amplitude is ``sqrt(sum_band A^2 / kappa)``.
    """
    win = np.hanning(W + 2)[1:-1]
    return pad * W * float((win**2).sum()) / float(win.sum()) ** 2


def combination_tones(peaks, order: int = 6) -> set:
    """Integer combinations sum a_i p_i of peaks (k, m), with their order 0 < sum |a_i| <= order.

    Parameters
    ----------
    peaks : list of tuple (float, int)
        (k, m) per peak.
    order : int, default 6
        The largest sum |a_i|.

    Returns
    -------
    set of tuple (float, int, int)
        (k, m, order) per combination.
    """
    out = set()
    for coef in itertools.product(range(-order, order + 1), repeat=len(peaks)):
        n = sum(map(abs, coef))
        if 0 < n <= order:
            out.add(
                (sum(c * p[0] for c, p in zip(coef, peaks)), sum(c * p[1] for c, p in zip(coef, peaks)), n)
            )
    return out
