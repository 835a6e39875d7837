"""Analysis of a release: recoil, relaxation of the energy, and untying of saggings.

Array in, array out; plots take ``ax=None`` and return the Axes (drawn on a bare
matplotlib Figure, never pyplot, so no backend is switched and nothing is shown).  Reduced
units: time in tau, energies in epsilon, speeds in sigma/tau.

- :func:`recoil_peak`: the largest recoil speed of the free end and when.
- :func:`energy_ratio`: ``E_tot / E_0`` with ``E_0`` the total energy at the
  release (the first row of a release's report.csv) unless given.
- :func:`energy_steps`: sudden drops in the energy that stand out of its
  smooth decay (an untying sagging releases its stored energy at once).
- :func:`fit_relaxation`: ``y = a exp(-t/tau) + E_min`` by
  ``scipy.optimize.curve_fit``: a, tau, E_min with standard errors
  (square roots of the covariance diagonal) and ``R^2 = 1 - SS_res/SS_tot``;
  ``fits`` is False, with the reason, when R^2 is below ``r2_min``, the fit
  does not converge, or its parameters are not determined.
- :func:`sagging_counts`: the number of saggings per trajectory frame, from
  :func:`omm_coreshell.analysis.modes.detect_modes` when that module is importable
  (the untying shows as the count falling); None otherwise.
- :func:`analyze_release`: all of it for a release folder, writing
  ``relax.csv`` (the fit and the recoil, one row), ``energy_steps.csv`` and
  ``release.png``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "recoil_peak",
    "energy_ratio",
    "energy_steps",
    "RelaxationFit",
    "fit_relaxation",
    "relaxation_model",
    "sagging_counts",
    "untying_frames",
    "plot_recoil",
    "plot_relaxation",
    "release_figure",
    "analyze_release",
]


def recoil_peak(t: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(t at the peak, peak speed) of the recoil: the largest ``v``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time since the release, in tau.
    v : ndarray, shape (n,)
        Recoil speed of the free end, in sigma/tau, positive away from the fixed wall; NaNs are skipped.

    Returns
    -------
    t_peak : float
        Time of the peak, in tau.
    v_peak : float
        The peak speed, in sigma/tau.

    Raises
    ------
    ValueError
        If there are no samples.
    """
    t, v = np.asarray(t, float), np.asarray(v, float)
    if t.size == 0:
        raise ValueError("no samples")
    k = int(np.nanargmax(v))
    return float(t[k]), float(v[k])


def energy_ratio(e_total: np.ndarray, e0: float | None = None) -> np.ndarray:
    """``E_tot / E_0``; ``E_0`` defaults to ``e_total[0]`` (the release).

    Parameters
    ----------
    e_total : ndarray, shape (n,)
        Total energy, in epsilon.
    e0 : float, optional
        E_0, in epsilon; default ``e_total[0]``.

    Returns
    -------
    ndarray, shape (n,)
        E_tot / E_0 (dimensionless).

    Raises
    ------
    ValueError
        If E_0 is 0.
    """
    e = np.asarray(e_total, float)
    e0 = e[0] if e0 is None else float(e0)
    if e0 == 0:
        raise ValueError("E_0 = 0: the ratio E_tot/E_0 is undefined")
    return e / e0


def relaxation_model(t, a, tau, e_min):
    """``a exp(-t/tau) + E_min``.

    Parameters
    ----------
    t : array_like
        Time since the release, in tau.
    a : float
        Amplitude, in the units of y.
    tau : float
        Decay time, in tau.
    e_min : float
        Asymptote E_min, in the units of y.

    Returns
    -------
    ndarray
        The model at each t, shape of ``t``.
    """
    return a * np.exp(-np.asarray(t, float) / tau) + e_min


def _rolling_median(x: np.ndarray, half: int) -> np.ndarray:
    """Median of x[i-half : i+half+1] without x[i] itself, shape=(n,)."""
    n = x.size
    out = np.empty(n)
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        nb = np.concatenate([x[lo:i], x[i + 1 : hi]])
        out[i] = np.median(nb) if nb.size else 0.0
    return out


def energy_steps(
    t: np.ndarray,
    e: np.ndarray,
    *,
    smooth: np.ndarray | None = None,
    n_sigma: float = 6.0,
    min_drop: float = 0.02,
    half_window: int = 5,
) -> dict:
    """Sudden drops of ``e`` (e.g. E_tot/E_0) against time.

    The smooth decay is taken out first: ``r = e - smooth`` when a smooth curve is given (the
    fitted exponential, shape=(n,)), else ``r = e``.  With ``dr_i = r_{i+1} - r_i``, a step between
    samples i and i+1 is a drop that stands out of its neighbourhood:
    ``m_i - dr_i > max(n_sigma * s, min_drop * (max(e) - min(e)))``, where ``m_i`` is the median of
    the neighbouring differences (``half_window`` either side) and ``s_i`` the robust noise of the
    differences, ``1.4826 median(|dr - m|)`` over all of them or over the neighbours of i,
    whichever is larger (a decay that the smooth curve misses locally is not a step).  Neighbouring
    flagged intervals merge into one step.
    Without a smooth curve a fast, coarsely sampled decay can itself look like a step.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time, in tau.
    e : ndarray, shape (n,)
        The energy curve (e.g. E_tot/E_0).
    smooth : ndarray, shape (n,), optional
        The smooth decay to take out (the fitted exponential).
    n_sigma : float, default 6.0
        Threshold in units of the robust noise s.
    min_drop : float, default 0.02
        Least drop, as a fraction of max(e) - min(e).
    half_window : int, default 5
        Neighbouring differences either side for the medians.

    Returns
    -------
    dict of ndarray
        One entry per step: ``index`` (i of the first interval), ``t`` (time midway through the step,
        tau), ``drop`` (e before minus e after, positive) and ``excess`` (the part of the drop beyond the
        neighbourhood's decay).  Empty arrays when there is no step or fewer than 4 samples.
    """
    t, e = np.asarray(t, float), np.asarray(e, float)
    empty = {"index": np.zeros(0, int), "t": np.zeros(0), "drop": np.zeros(0), "excess": np.zeros(0)}
    if e.size < 4:
        return empty
    de = np.diff(e if smooth is None else e - np.asarray(smooth, float))
    m = _rolling_median(de, half_window)
    excess = m - de
    dev = np.abs(de - m)
    s = np.maximum(1.4826 * np.median(dev), 1.4826 * _rolling_median(dev, half_window))
    span = float(np.nanmax(e) - np.nanmin(e))
    threshold = np.maximum(n_sigma * s, max(min_drop * span, 1e-300))
    flagged = np.flatnonzero(excess > threshold)
    if flagged.size == 0:
        return empty
    groups = np.split(flagged, np.flatnonzero(np.diff(flagged) > 1) + 1)
    index = np.array([g[0] for g in groups])
    last = np.array([g[-1] for g in groups])
    excess_drop = np.array([-(de[a : b + 1] - m[a : b + 1]).sum() for a, b in zip(index, last)])
    return {
        "index": index,
        "t": 0.5 * (t[index] + t[last + 1]),
        "drop": e[index] - e[last + 1],
        "excess": excess_drop,
    }


@dataclass(frozen=True)
class RelaxationFit:
    """``E_tot/E_0 = a exp(-t/tau) + E_min`` fitted; ``*_err`` are standard errors.

    Parameters
    ----------
    a : float
        Amplitude (dimensionless, as E_tot/E_0).
    tau : float
        Decay time, in tau.
    e_min : float
        Asymptote E_min (dimensionless).
    a_err, tau_err, e_min_err : float
        Standard errors (square roots of the covariance diagonal); tau_err in tau.
    r2 : float
        R^2 = 1 - SS_res/SS_tot.
    n : int
        Number of finite points fitted.
    fits : bool
        The model describes the data (R^2 >= r2_min and every parameter determined).
    message : str
        Why not, or caveats (tau beyond the data: E_min is an extrapolation); "" when none.
    """

    a: float
    tau: float
    e_min: float
    a_err: float
    tau_err: float
    e_min_err: float
    r2: float
    n: int
    fits: bool
    message: str

    def __str__(self) -> str:
        text = (
            f"E_tot/E_0 = a exp(-t/tau) + E_min: a = {self.a:.4g} +- {self.a_err:.2g}, "
            f"tau = {self.tau:.4g} +- {self.tau_err:.2g} tau, E_min = {self.e_min:.4g} +- "
            f"{self.e_min_err:.2g}, R^2 = {self.r2:.4f} ({self.n} points)"
        )
        return text + (
            ""
            if self.fits and not self.message
            else (" -- DOES NOT FIT: " if not self.fits else " -- note: ") + self.message
        )


def _nan_fit(n: int, reason: str) -> RelaxationFit:
    nan = math.nan
    return RelaxationFit(nan, nan, nan, nan, nan, nan, nan, n, False, reason)


def fit_relaxation(t: np.ndarray, y: np.ndarray, *, r2_min: float = 0.9) -> RelaxationFit:
    """Fit ``y = a exp(-t/tau) + E_min`` (t in tau since the release, y = E_tot/E_0).

    Starting guess: E_min = mean of the last tenth, a = y[0] - E_min, tau = the time y first falls
    below E_min + a/e.  tau is bounded to be positive (between 1e-9 and 1e6 times the time span).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time since the release, in tau; points where t or y is not finite are left out.
    y : ndarray, shape (n,)
        E_tot/E_0; n >= 4 finite points are needed.
    r2_min : float, default 0.9
        Least R^2 for the fit to count as fitting.

    Returns
    -------
    RelaxationFit
        The fit; all NaN with ``fits`` False and the reason when there are too few points, all at one
        time, or the fit does not converge.
    """
    from scipy.optimize import curve_fit

    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    n = t.size
    if n < 4:
        return _nan_fit(n, f"{n} points: too few to fit three parameters")
    span = float(t.max() - t.min())
    if span <= 0:
        return _nan_fit(n, "all points at one time")
    tail = max(1, n // 10)
    e_min0 = float(np.mean(y[np.argsort(t)][-tail:]))
    a0 = float(y[np.argmin(t)] - e_min0)
    below = np.flatnonzero(np.sign(a0) * (y - (e_min0 + a0 / math.e)) <= 0)
    tau0 = float(t[below[0]] - t.min()) if below.size else span / 3
    tau0 = min(max(tau0, span / n), span)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            popt, pcov = curve_fit(
                relaxation_model,
                t,
                y,
                p0=[a0, tau0, e_min0],
                bounds=([-np.inf, 1e-9 * span, -np.inf], [np.inf, 1e6 * span, np.inf]),
                maxfev=20000,
            )
    except (RuntimeError, ValueError) as exc:
        return _nan_fit(n, f"the fit did not converge ({exc})")
    a, tau, e_min = (float(p) for p in popt)
    err = np.sqrt(np.diag(pcov)) if np.all(np.isfinite(pcov)) else np.full(3, np.inf)
    resid = y - relaxation_model(t, *popt)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan
    reasons, notes = [], []
    if not math.isfinite(r2) or r2 < r2_min:
        reasons.append(f"R^2 = {r2:.3g} is below {r2_min:g}: the data are not an exponential decay")
    if not np.all(np.isfinite(err)) or err[1] > abs(tau):
        reasons.append(
            "the parameters are not determined by the data (the covariance is infinite or "
            "the error of tau exceeds tau)"
        )
    if not reasons and tau > span:
        notes.append(f"tau = {tau:.3g} exceeds the time followed ({span:.3g} tau): E_min is an extrapolation")
    return RelaxationFit(
        a,
        tau,
        e_min,
        float(err[0]),
        float(err[1]),
        float(err[2]),
        r2,
        n,
        fits=not reasons,
        message="; ".join(reasons + notes),
    )


# --------------------------------------------------------------------------------------------
# Untying with the mode analysis
def sagging_counts(release_dir: str | Path, stride: int = 1):
    """(steps, n_sagging) per trajectory frame of a release, from the mode analysis.

    The counts come from :func:`omm_coreshell.analysis.modes.detect_modes`: the state at the release
    (topology.pdb) first, then every ``stride``-th frame of trajectory.dcd.

    Parameters
    ----------
    release_dir : str or Path
        The release folder (scene.toml, topology.pdb, trajectory.dcd and the release's description).
    stride : int, default 1
        Read every ``stride``-th trajectory frame.

    Returns
    -------
    tuple of ndarray or None
        (steps, n_sagging), shape (n_frames + 1,) each, ints (n_frames: the frames read); None when the
        mode analysis cannot be imported.
    """
    try:
        from .modes import detect_modes
    except ImportError:
        return None
    import mdtraj as md

    from ..model.forces import lattice_of
    from ..model.scene import load_scene
    from ..run.quiet import keep_off_stdout_iter
    from ..run.release import read_release

    release_dir = Path(release_dir)
    scene = load_scene(release_dir / "scene.toml")
    lattice = lattice_of(scene)
    R_in = None if scene.core is None else scene.core.R_in
    # The state at the release (topology.pdb), then every stride-th frame.
    x0 = md.load(str(release_dir / "topology.pdb")).xyz[0].astype(float)
    # OpenMM's DCDReporter writes frames at the multiples of its interval (its header's first
    # step is always the interval), so frame k of a release from step s0 is at (s0 // I + 1 + k) I.
    s0 = int(read_release(release_dir)["step"])
    interval = scene.run.trajectory_interval
    first = (s0 // interval + 1) * interval
    steps = [s0]
    counts = [detect_modes(x0, lattice, scene.shell.R0, R_in).n_sagging]
    k = 0
    chunks = md.iterload(
        str(release_dir / "trajectory.dcd"), top=str(release_dir / "topology.pdb"), chunk=100, stride=stride
    )
    for chunk in keep_off_stdout_iter(chunks):
        for j in range(chunk.n_frames):
            steps.append(first + k * interval * stride)
            counts.append(detect_modes(chunk.xyz[j].astype(float), lattice, scene.shell.R0, R_in).n_sagging)
            k += 1
    return np.asarray(steps, int), np.asarray(counts, int)


def untying_frames(steps: np.ndarray, n_sagging: np.ndarray) -> np.ndarray:
    """Steps at which the sagging count falls (an untying).

    Parameters
    ----------
    steps : ndarray, shape (n,)
        Step of each frame.
    n_sagging : ndarray, shape (n,)
        Sagging count of each frame.

    Returns
    -------
    ndarray, shape (n_untyings,)
        The step of each frame whose count is below the previous frame's.
    """
    steps, n_sagging = np.asarray(steps), np.asarray(n_sagging)
    return steps[1:][np.diff(n_sagging) < 0]


# --------------------------------------------------------------------------------------------
# Pictures
def _new_axes():
    # A bare Figure (Agg canvas when saved): no pyplot, so no backend is switched or window opened.
    from matplotlib.figure import Figure

    return Figure(figsize=(4.5, 3.4), constrained_layout=True).subplots()


def _style(ax):
    ax.tick_params(direction="in", top=True, right=True)
    ax.grid(False)


def plot_recoil(t, v, ax=None):
    """Recoil speed of the free end against time since the release, its peak marked.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time since the release, in tau.
    v : array_like, shape (n,)
        Recoil speed, in sigma/tau.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new bare Figure's Axes.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn on.
    """
    if ax is None:
        ax = _new_axes()
    t_p, v_p = recoil_peak(t, v)
    ax.plot(t, v, "-", color="tab:blue", lw=1.2, label=r"$v_{\rm recoil}$")
    ax.plot([t_p], [v_p], "o", color="tab:red", ms=5, label=f"peak {v_p:.3g} at t = {t_p:.3g}")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel(r"$t - t_{\rm release}$ ($\tau$)")
    ax.set_ylabel(r"$v_{\rm recoil}$ ($\sigma/\tau$)")
    ax.legend(frameon=False, fontsize=8)
    _style(ax)
    return ax


def plot_relaxation(
    t,
    y,
    fit: RelaxationFit | None = None,
    steps: dict | None = None,
    untyings: np.ndarray | None = None,
    ax=None,
):
    """E_tot/E_0 against time since the release, the fit and the steps (thin lines).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time since the release, in tau.
    y : array_like, shape (n,)
        E_tot/E_0.
    fit : RelaxationFit, optional
        Drawn when its tau is finite (grey when it does not fit).
    steps : dict, optional
        :func:`energy_steps`'s result; a vertical line at each step's ``t``.
    untyings : ndarray, optional
        Untying times, in tau since the release; a dashed vertical line at each.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new bare Figure's Axes.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn on.
    """
    if ax is None:
        ax = _new_axes()
    ax.plot(t, y, "o", ms=2.5, color="k", label=r"$E_{\rm tot}/E_0$")
    if fit is not None and math.isfinite(fit.tau):
        tt = np.linspace(np.min(t), np.max(t), 400)
        label = (
            rf"$a e^{{-t/\tau}} + E_{{\min}}$: $\tau$ = {fit.tau:.3g}, $E_{{\min}}$ = {fit.e_min:.3g}, "
            rf"$R^2$ = {fit.r2:.3f}" + ("" if fit.fits else " (does not fit)")
        )
        ax.plot(
            tt,
            relaxation_model(tt, fit.a, fit.tau, fit.e_min),
            "-",
            color="tab:red" if fit.fits else "0.5",
            lw=1.2,
            label=label,
        )
    if steps is not None:
        for k, ts in enumerate(steps["t"]):
            ax.axvline(ts, color="tab:green", lw=0.7, label="energy step" if k == 0 else None)
    if untyings is not None:
        for k, ts in enumerate(untyings):
            ax.axvline(ts, color="tab:purple", lw=0.7, ls="--", label="sagging unties" if k == 0 else None)
    ax.set_xlabel(r"$t - t_{\rm release}$ ($\tau$)")
    ax.set_ylabel(r"$E_{\rm tot}/E_0$")
    ax.legend(frameon=False, fontsize=7)
    _style(ax)
    return ax


def release_figure(df, fit, steps, untyings=None, path=None):
    """Two panels (recoil; relaxation) from a release's report (a DataFrame); saved to ``path``.

    Parameters
    ----------
    df : DataFrame
        The release's report.csv: columns t_release (tau), v_recoil (sigma/tau), E_total (epsilon).
    fit : RelaxationFit or None
        As for :func:`plot_relaxation`.
    steps : dict or None
        As for :func:`plot_relaxation`.
    untyings : ndarray, optional
        As for :func:`plot_relaxation`.
    path : str or Path, optional
        Where to save the figure (150 dpi); not saved when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6), constrained_layout=True)
    a1, a2 = fig.subplots(1, 2)
    t = df["t_release"].to_numpy()
    plot_recoil(t, df["v_recoil"].to_numpy(), ax=a1)
    plot_relaxation(t, energy_ratio(df["E_total"].to_numpy()), fit, steps, untyings, ax=a2)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def analyze_release(
    release_dir: str | Path, *, r2_min: float = 0.9, modes: bool = True, write: bool = True
) -> dict:
    """Analyze a release folder: recoil peak, fit, energy steps and (if available) untyings.

    The energy steps are found against the fitted exponential when it fits.

    Parameters
    ----------
    release_dir : str or Path
        The release folder (report.csv, scene.toml, the release's description, the trajectory).
    r2_min : float, default 0.9
        As for :func:`fit_relaxation`.
    modes : bool, default True
        Count saggings with the mode analysis (:func:`sagging_counts`) to find the untyings.
    write : bool, default True
        Write relax.csv (one row: L_over_L0, t_peak, v_peak, the fit, n_energy_steps, n_untyings, -1
        when unknown), energy_steps.csv and release.png in ``release_dir``.

    Returns
    -------
    dict
        ``fit`` (RelaxationFit), ``t_peak`` (tau), ``v_peak`` (sigma/tau), ``steps`` (dict of arrays),
        ``untyings`` (times in tau since the release, or None when the mode analysis is unavailable),
        ``sagging`` ((steps, counts) or None) and ``notes`` (list of str).
    """
    import pandas as pd

    from ..run.release import read_release

    release_dir = Path(release_dir)
    df = pd.read_csv(release_dir / "report.csv")
    meta = read_release(release_dir)
    t = df["t_release"].to_numpy()
    y = energy_ratio(df["E_total"].to_numpy())
    fit = fit_relaxation(t, y, r2_min=r2_min)
    t_p, v_p = recoil_peak(t, df["v_recoil"].to_numpy())
    smooth = relaxation_model(t, fit.a, fit.tau, fit.e_min) if fit.fits else None
    steps = energy_steps(t, y, smooth=smooth)
    notes = []
    sag, untyings = None, None
    if modes:
        try:
            sag = sagging_counts(release_dir)
        except Exception as exc:  # the mode analysis is another module's; report, do not fail
            notes.append(f"the mode analysis failed: {exc}")
            sag = None
        if sag is None and not notes:
            notes.append(
                "omm_coreshell.analysis.modes is not importable: untying read from the energy steps only"
            )
        elif sag is not None:
            from ..model.scene import load_scene

            dt = load_scene(release_dir / "scene.toml").dynamics.dt
            untyings = (untying_frames(*sag) - int(meta["step"])) * dt
    if len(steps["t"]) and fit.fits:
        notes.append(f"{len(steps['t'])} energy step(s): the single exponential averages over them")
    result = {
        "fit": fit,
        "t_peak": t_p,
        "v_peak": v_p,
        "steps": steps,
        "untyings": untyings,
        "sagging": sag,
        "notes": notes,
    }
    if write:
        row = {
            "L_over_L0": meta["L_over_L0"],
            "t_peak": t_p,
            "v_peak": v_p,
            **asdict(fit),
            "n_energy_steps": len(steps["t"]),
            "n_untyings": -1 if untyings is None else len(untyings),
        }
        pd.DataFrame([row]).to_csv(release_dir / "relax.csv", index=False)
        pd.DataFrame(steps).to_csv(release_dir / "energy_steps.csv", index=False)
        release_figure(df, fit, steps, untyings, release_dir / "release.png")
    return result
