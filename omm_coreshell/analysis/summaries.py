"""Summaries of a run's tables: the order of the modes, a value read at L/L0, the force curve in numbers.

Arrays and tables in, tables and numbers out (numpy, pandas): what the study's experiments
(:mod:`omm_coreshell.study.experiments`) write beside their figures, usable on any run folder's
report.csv, modes.csv and transitions.csv.  Reduced LJ units.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["mode_onsets", "value_at", "transitions_with_force", "force_summary"]


def mode_onsets(modes: pd.DataFrame) -> pd.DataFrame:
    """The order of the modes: one row per mode seen, in order of appearance.

    Parameters
    ----------
    modes : DataFrame
        modes.csv (columns L_over_L0, modes ';'-separated, Eb_Es, <mode>_Eb_Es).

    Returns
    -------
    DataFrame
        Columns mode, L_first (L/L0 of the first analyzed frame showing it), L_last, n_frames,
        Eb_Es_median (median over those frames of E_b/E_s on the mode's own region; NaN if the
        analysis gives none) and Eb_Es_shell (median of the whole shell's E_b/E_s there).
    """
    rows = {}
    x = modes["L_over_L0"].to_numpy(float)
    labels = modes["modes"].fillna("").astype(str).to_numpy()
    for i, lab in enumerate(labels):
        for m in [s for s in lab.split(";") if s]:
            r = rows.setdefault(m, {"mode": m, "first": i, "idx": []})
            r["idx"].append(i)
    out = []
    for m, r in sorted(rows.items(), key=lambda kv: kv[1]["first"]):
        idx = np.array(r["idx"])
        col = f"{m}_Eb_Es"
        region = modes[col].to_numpy(float)[idx] if col in modes else np.full(len(idx), np.nan)
        out.append(
            {
                "mode": m,
                "L_first": x[idx[0]],
                "L_last": x[idx[-1]],
                "n_frames": len(idx),
                "Eb_Es_median": float(np.nanmedian(region)) if np.isfinite(region).any() else np.nan,
                "Eb_Es_shell": float(np.nanmedian(modes["Eb_Es"].to_numpy(float)[idx])),
            }
        )
    return pd.DataFrame(out, columns=["mode", "L_first", "L_last", "n_frames", "Eb_Es_median", "Eb_Es_shell"])


def value_at(x: np.ndarray, y: np.ndarray, at) -> np.ndarray:
    """y linearly interpolated at ``at`` (x in any order; NaN outside the range of x).

    Parameters
    ----------
    x : array_like, shape (n,)
        Abscissae, any order.
    y : array_like, shape (n,)
        Ordinates.
    at : array_like
        Where to read y.

    Returns
    -------
    ndarray
        y at ``at``, shape of ``at``.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    return np.interp(np.asarray(at, float), x[order], y[order], left=np.nan, right=np.nan)


def transitions_with_force(
    transitions: pd.DataFrame, report: pd.DataFrame, curves: pd.DataFrame
) -> pd.DataFrame:
    """transitions.csv with the wall force F, F/F_0 and E_b/E_s at each transition's L/L0.

    Parameters
    ----------
    transitions : DataFrame
        transitions.csv.
    report : DataFrame
        report.csv (L_over_L0, F_wall).
    curves : DataFrame
        :func:`~omm_coreshell.analysis.response.response_curves` (L_over_L0, F_over_F0, Eb_Es).

    Returns
    -------
    DataFrame
        A copy of ``transitions`` with the columns F (epsilon/sigma), F_over_F0 and Eb_Es.
    """
    tr = transitions.copy()
    at = tr["L_over_L0"].to_numpy(float)
    tr["F"] = value_at(report["L_over_L0"], report["F_wall"], at)
    tr["F_over_F0"] = value_at(curves["L_over_L0"], curves["F_over_F0"], at)
    tr["Eb_Es"] = value_at(curves["L_over_L0"], curves["Eb_Es"], at)
    return tr


def force_summary(
    report: pd.DataFrame,
    transitions: pd.DataFrame,
    L0: float,
    R0: float,
    t: float,
    ks: float,
    band=(0.2, 0.6),
) -> dict:
    """The force curve in numbers.

    report: report.csv (columns L, L_shell, F_wall); transitions: transitions.csv.  Returns
    F_max and where (``dL = L0 - L``, sigma), the first jump of F (dL, F just before and after,
    from transitions.csv), and the modulus of the loading branch: a straight line
    ``F = k (L0 - L_shell)`` fitted to the rows before the first jump of F (or F_max) with F
    between ``band`` times the largest F there
    (the shell's own length, not the walls', so the walls' soft indentation is left out),
    ``Y_initial = k L0 / A`` with A = 2 pi R0 t, next to the lattice's continuum value
    ``Y_lattice = 2 ks / (sqrt(3) t)`` (Y2D / t, docs/model.md).  Forces in epsilon/sigma, moduli in
    epsilon/sigma^3.

    Parameters
    ----------
    report : DataFrame
        report.csv (columns L, L_shell, F_wall, and L_over_L0 if present).
    transitions : DataFrame
        transitions.csv (its ``jump_F`` rows).
    L0 : float
        Built length, in sigma.
    R0 : float
        Radius, in sigma.
    t : float
        Thickness, in sigma.
    ks : float
        Stretching stiffness, in epsilon/sigma^2.
    band : tuple of float, default (0.2, 0.6)
        The fraction of the loading branch's largest F fitted.

    Returns
    -------
    dict
        F_max, dL_at_F_max, dL_first_jump, F_before_jump, F_after_jump (NaN without a jump),
        Y_initial (NaN with fewer than 3 rows in the band) and Y_lattice.
    """
    d = L0 - report["L"].to_numpy(float)
    d_shell = L0 - report["L_shell"].to_numpy(float)
    F = report["F_wall"].to_numpy(float)
    i = int(np.nanargmax(F))
    jumps = transitions[transitions["kind"] == "jump_F"] if len(transitions) else transitions
    first = jumps.iloc[0] if len(jumps) else None
    # the loading branch ends at the first jump of F (buckling), or at F_max if F never jumps
    x = report["L_over_L0"].to_numpy(float) if "L_over_L0" in report else 1 - d / L0
    before = np.flatnonzero(x > first["L_over_L0"]) if first is not None else np.arange(i + 1)
    end = int(np.nanargmax(F[: before[-1] + 1])) if len(before) else i  # the peak before the jump
    peak = float(F[end])
    idx = np.arange(len(F))
    sel = (idx <= end) & (F >= band[0] * peak) & (F <= band[1] * peak)
    k = float(np.polyfit(d_shell[sel], F[sel], 1)[0]) if sel.sum() >= 3 else np.nan
    return {
        "F_max": float(F[i]),
        "dL_at_F_max": float(d[i]),
        "dL_first_jump": float((1 - first["L_over_L0"]) * L0) if first is not None else np.nan,
        "F_before_jump": float(first["before"]) if first is not None else np.nan,
        "F_after_jump": float(first["after"]) if first is not None else np.nan,
        "Y_initial": k * L0 / (2 * np.pi * R0 * t),
        "Y_lattice": 2 * ks / (np.sqrt(3) * t),
    }
