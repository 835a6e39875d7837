"""The spectra of the mode detection (analysis/modes.py): the lattice phases, the window's 2-D
amplitude spectrum, the ring profile's spectrum, Parseval's factor of the Hann window and the
combination tones of a set of peaks."""

from __future__ import annotations

import numpy as np

from ..model.lattice import ShellLattice
from .shape import reference_azimuth

__all__ = ["window_spectrum"]


def _phase(lattice: ShellLattice) -> np.ndarray:
    """exp(-i m phi_ref), shape=(M, N, n_m) for m = 0 .. N//2 - 1 (cached per lattice)."""
    key = (lattice.n_per_ring, lattice.n_rings)
    if key not in _PHASES:
        m = np.arange(lattice.n_per_ring // 2)
        _PHASES.clear()
        _PHASES[key] = np.exp(-1j * reference_azimuth(lattice)[..., None] * m)
    return _PHASES[key]


_PHASES: dict = {}


def window_spectrum(f: np.ndarray, phase: np.ndarray, h: float, pad: int = 2):
    """Amplitude spectrum of a windowed field on the lattice.

    Parameters
    ----------
    f : ndarray, shape (W, N)
        A real field on W consecutive rings.
    phase : ndarray, shape (W, N, n_m)
        exp(-i m phi_ref) from the lattice, for m = 0 .. N//2 - 1.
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


def _profile_spectrum(p: np.ndarray, h: float, pad: int = 2):
    """Amplitude spectrum of a ring profile (shape=(W,)), linear trend removed:
    (k, A, concentration-ready power)."""
    W = len(p)
    j = np.arange(W)
    p = p - np.polyval(np.polyfit(j, p, 1), j)
    win = np.hanning(W + 2)[1:-1]
    F = np.fft.fft(win * p, n=pad * W)
    k = 2 * np.pi * np.fft.fftfreq(pad * W, d=h)
    return k, 2 * np.abs(F) / win.sum()


def _combinations(peaks, order: int = 6):
    """Integer combinations sum a_i p_i of peaks (k, m), with their order 0 < sum |a_i| <= order:
    a set of (k, m, order)."""
    import itertools

    out = set()
    for coef in itertools.product(range(-order, order + 1), repeat=len(peaks)):
        n = sum(map(abs, coef))
        if 0 < n <= order:
            out.add(
                (sum(c * p[0] for c, p in zip(coef, peaks)), sum(c * p[1] for c, p in zip(coef, peaks)), n)
            )
    return out


def _kappa(W: int, pad: int = 2) -> float:
    """Sum over bins of A^2 for a unit sinusoid: npad sum(hann^2) / (sum hann)^2 (Parseval)."""
    win = np.hanning(W + 2)[1:-1]
    return pad * W * float((win**2).sum()) / float(win.sum()) ** 2
