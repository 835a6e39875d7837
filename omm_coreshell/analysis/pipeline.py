"""A run folder in; its modes, transitions, response figure and shell pictures out.

``analyze_run(DIR)`` reads ``scene.toml``, ``report.csv``, ``topology.pdb``
and ``trajectory.dcd`` and writes beside them:

- ``modes.csv``: one row per analyzed frame: ``step``, ``L_over_L0``,
  ``modes`` (';'-separated, MODES order), ``n_sagging``, ``Eb_Es`` (whole
  shell, from the per-bead energies), then for every mode ``<mode>_z_lo``,
  ``<mode>_z_hi`` (sigma), ``<mode>_fraction`` (of the rings),
  ``<mode>_amplitude`` (sigma) and ``<mode>_Eb_Es``
  (E_bend / E_stretch over the beads of the mode's region), empty where the
  mode is absent;
- ``transitions.csv``: ``L_over_L0``, ``kind``, ``before``, ``after``,
  ``step``, ``modes_before``, ``modes_after``.  Kinds: ``jump_E_tot`` and
  ``jump_F`` (before/after: the fitted values either side), ``kink_Eb_Es``
  (before/after: the slopes d(E_b/E_s)/d(L/L0) either side), ``modes`` (the
  set of modes changed between two analyzed frames; before/after: the sets,
  with the number of saggings as ``sagging x2``).  modes_before/modes_after
  are the sets of the analyzed frames on either side;
- ``response.png``: the four panels (plot.plot_response);
- ``pictures/shell_<step>.png``: the shell at each transition (the first
  analyzed frame at or after it) and at the chosen frames.

Frame k of trajectory.dcd holds step ``(k + 1) * run.trajectory_interval`` (``run.folder.frame_step``;
never the DCD header, which OpenMM rewrites past 2^31 steps).
The trajectory is read with ``mdtraj.iterload`` in chunks, so memory stays
flat and time is linear in its length; only the frames to be pictured are
kept.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..model.forces import build_system
from ..run.folder import frame_step, run_first_step
from ..run.integrity import read_report, read_run_scene, read_topology
from ..run.quiet import keep_off_stdout, keep_off_stdout_iter
from ..run.wall_track import report_track, wall_track
from .energy_map import bead_energies, region_energies
from .modes import MODES, ModeCriteria, detect_modes
from .response import find_transitions, response_curves

__all__ = [
    "analyze_run",
    "iter_frames",
    "frame_count",
    "mode_columns",
    "curve_transitions",
    "frame_row",
    "transitions_table",
    "MAX_PICTURES",
]

#: At most this many shell pictures per analysis (transitions first, then chosen frames).
MAX_PICTURES = 24


def frame_count(dcd: str | Path) -> int:
    """Frames in a DCD file (from its header, without reading the frames).

    Parameters
    ----------
    dcd : str or Path
        The DCD file.

    Returns
    -------
    int
        The number of frames.
    """
    from mdtraj.formats import DCDTrajectoryFile

    with keep_off_stdout(), DCDTrajectoryFile(str(dcd)) as fh:
        return len(fh)


def iter_frames(run_dir: str | Path, every: int = 1, chunk: int = 50):
    """Yield (frame index, step, positions) through the run's trajectory, every ``every``-th frame.

    Read with mdtraj.iterload in chunks; the step comes from the frame's index and the run
    (:func:`~omm_coreshell.run.folder.frame_step`), never from the DCD header.

    Parameters
    ----------
    run_dir : str or Path
        The run folder (scene.toml, topology.pdb, trajectory.dcd).
    every : int, default 1
        Read every n-th frame.
    chunk : int, default 50
        Frames per chunk read.

    Yields
    ------
    k : int
        The frame index in trajectory.dcd (0, every, 2 every, ...).
    step : int
        The frame's step.
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma (float64).
    """
    import mdtraj as md

    run_dir = Path(run_dir)
    scene = read_run_scene(run_dir)
    top = read_topology(run_dir)
    # the step from the frame's index and the run (never the DCD header: folder.frame_step)
    interval, first = scene.run.trajectory_interval, run_first_step(run_dir)
    k = 0
    pieces = md.iterload(str(run_dir / "trajectory.dcd"), top=top, chunk=chunk, stride=every)
    for piece in keep_off_stdout_iter(pieces):
        for x in piece.xyz:
            yield k, frame_step(k, interval, first), x.astype(float)
            k += every


def mode_columns() -> list[str]:
    """The columns of modes.csv, in order.

    Returns
    -------
    list of str
        step, L_over_L0, modes, n_sagging, Eb_Es, then <mode>_z_lo, <mode>_z_hi, <mode>_fraction,
        <mode>_amplitude and <mode>_Eb_Es for every mode in MODES order.
    """
    cols = ["step", "L_over_L0", "modes", "n_sagging", "Eb_Es"]
    for m in MODES:
        cols += [f"{m}_z_lo", f"{m}_z_hi", f"{m}_fraction", f"{m}_amplitude", f"{m}_Eb_Es"]
    return cols


def _label(fm) -> str:
    lab = fm.label()
    return lab.replace("sagging", f"sagging x{fm.n_sagging}") if fm.n_sagging > 1 else lab


def curve_transitions(report: pd.DataFrame, curves: pd.DataFrame) -> list[dict]:
    """The transitions of the curves: jumps of E_tot and F, kinks of E_b/E_s.

    Parameters
    ----------
    report : DataFrame
        report.csv (step, E_total, F_wall).
    curves : DataFrame
        :func:`~omm_coreshell.analysis.response.response_curves` of it (L_over_L0, Eb_Es).

    Returns
    -------
    list of dict
        One per transition: L_over_L0, kind (``jump_E_tot``, ``jump_F``, ``kink_Eb_Es``), before,
        after, step (the report row's).
    """
    x = curves["L_over_L0"].to_numpy(float)
    out = []
    for name, col, kinds in (
        ("E_tot", report["E_total"], ("jump",)),
        ("F", report["F_wall"], ("jump",)),
        ("Eb_Es", curves["Eb_Es"], ("kink",)),
    ):
        for t in find_transitions(x, col.to_numpy(float), name, kinds):
            out.append(
                {
                    "L_over_L0": t.x,
                    "kind": f"{t.kind}_{name}",
                    "before": t.before,
                    "after": t.after,
                    "step": int(report["step"].iloc[t.index]),
                }
            )
    return out


def frame_row(step: int, l_over_l0: float, fm, energies: dict) -> dict:
    """One row of modes.csv: the frame's modes, their regions and E_b/E_s, the whole shell's E_b/E_s.

    Parameters
    ----------
    step : int
        The frame's step.
    l_over_l0 : float
        Its L/L0.
    fm : FrameModes
        :func:`~omm_coreshell.analysis.modes.detect_modes` of the frame.
    energies : dict
        :func:`~omm_coreshell.analysis.energy_map.bead_energies` of the frame.

    Returns
    -------
    dict
        Column -> value (the columns of :func:`mode_columns` for the modes present).
    """
    whole = region_energies(energies, np.ones(len(energies["stretch"]), bool))  # every bead
    row = {
        "step": step,
        "L_over_L0": l_over_l0,
        "modes": fm.label(),
        "n_sagging": fm.n_sagging,
        "Eb_Es": whole["Eb_Es"],
    }
    for m in MODES:
        if m in fm.modes:
            lo, hi = fm.regions[m]
            reg = region_energies(energies, fm.masks[m]) if m in fm.masks else {"Eb_Es": np.nan}
            row.update(
                {
                    f"{m}_z_lo": lo,
                    f"{m}_z_hi": hi,
                    f"{m}_fraction": fm.fraction.get(m, np.nan),
                    f"{m}_amplitude": fm.amplitude.get(m, np.nan),
                    f"{m}_Eb_Es": reg["Eb_Es"],
                }
            )
    return row


def transitions_table(transitions: list[dict], modes: pd.DataFrame) -> pd.DataFrame:
    """transitions.csv: the transitions in step order, with the modes of the analyzed frames around each.

    Parameters
    ----------
    transitions : list of dict
        Those of the curves (:func:`curve_transitions`) and of the modes.
    modes : DataFrame
        modes.csv.

    Returns
    -------
    DataFrame
        Columns L_over_L0, kind, before, after, step, modes_before (the last analyzed frame before
        the step) and modes_after (the first at or after it).
    """
    tr = pd.DataFrame(transitions, columns=["L_over_L0", "kind", "before", "after", "step"])
    tr = tr.sort_values("step", kind="stable").reset_index(drop=True)
    msteps = modes["step"].to_numpy()
    labels = modes["modes"].to_numpy()

    def around(step):
        if not len(msteps):
            return "", ""
        i = np.searchsorted(msteps, step)  # first analyzed frame at or after step
        before = labels[i - 1] if i - 1 >= 0 else ""
        after = labels[min(i, len(labels) - 1)]
        return before, after

    ba = [around(s) for s in tr["step"]]
    tr["modes_before"] = [b for b, _ in ba]
    tr["modes_after"] = [a for _, a in ba]
    return tr


def analyze_run(
    run_dir: str | Path,
    every: int = 1,
    progress: bool = False,
    pictures: bool = True,
    picture_at=(),
    criteria: ModeCriteria | None = None,
    chunk: int = 50,
) -> pd.DataFrame:
    """Analyze a run folder (see the module docstring); returns modes.csv as a DataFrame.

    Writes modes.csv, transitions.csv and response.png into ``run_dir`` and, with ``pictures``,
    pictures/shell_<step>.png (at most :data:`MAX_PICTURES`; old pictures there are removed).

    Parameters
    ----------
    run_dir : str or Path
        The run folder (scene.toml, report.csv, topology.pdb, trajectory.dcd).
    every : int, default 1
        Analyze every n-th frame.
    progress : bool, default False
        A tqdm bar over frames.
    pictures : bool, default True
        Write pictures/ (transitions and ``picture_at``, plus the first and last analyzed frames).
    picture_at : sequence of float, default ()
        L/L0 values; the analyzed frame nearest each is pictured.
    criteria : ModeCriteria, optional
        The mode thresholds; default ``ModeCriteria()``.
    chunk : int, default 50
        Frames per chunk read (:func:`iter_frames`).

    Returns
    -------
    DataFrame
        modes.csv: one row per analyzed frame, columns :func:`mode_columns`.
    """
    from tqdm.auto import tqdm

    run_dir = Path(run_dir)
    scene = read_run_scene(run_dir)
    built = build_system(scene)
    lat = built.lattice
    sh = scene.shell
    L0, R0 = sh.length, sh.R0
    R_in = scene.core.R_in if scene.core is not None else None
    report = read_report(run_dir)
    curves = response_curves(report, L0, R0, sh.thickness)

    # transitions of the curves first: they say which frames to keep for pictures
    curve_tr = curve_transitions(report, curves)

    interval = scene.run.trajectory_interval
    n_frames = frame_count(run_dir / "trajectory.dcd")
    frame_steps = (np.arange(n_frames) + 1) * interval
    analyzed = np.arange(0, n_frames, every)
    want = set()
    for t in curve_tr:
        later = analyzed[frame_steps[analyzed] >= t["step"]]
        if len(later):
            want.add(int(later[0]))
    l_over_l0 = report_track(scene, report)

    if len(analyzed):
        want |= {int(analyzed[0]), int(analyzed[-1])}
        ax_ = np.array([l_over_l0(int(frame_steps[k])) for k in analyzed])
        for target in picture_at:
            if np.isfinite(ax_).any():
                want.add(int(analyzed[np.nanargmin(np.abs(ax_ - target))]))

    rows, kept, mode_tr = [], {}, []
    prev = None
    bar = tqdm(total=len(analyzed), unit="frame", disable=not progress, desc="analyze")
    wall_z = wall_track(built, report) if scene.walls is not None else None
    for k, step, pos in iter_frames(run_dir, every, chunk):
        fm = detect_modes(pos, lat, R0, R_in, criteria, t=sh.thickness)
        zm = wall_z(step) if wall_z is not None else None
        row = frame_row(step, l_over_l0(step), fm, bead_energies(pos, built, wall_moving_z=zm))
        rows.append(row)
        label = _label(fm)
        if prev is not None and label != prev[1]:
            mode_tr.append(
                {
                    "L_over_L0": row["L_over_L0"],
                    "kind": "modes",
                    "before": prev[1],
                    "after": label,
                    "step": step,
                }
            )
            want.add(k)
        if pictures and k in want and len(kept) < MAX_PICTURES:
            kept[k] = (step, row["L_over_L0"], pos, fm)
        prev = (step, label)
        bar.update(1)
    bar.close()

    modes_df = pd.DataFrame(rows, columns=mode_columns())
    modes_df.to_csv(run_dir / "modes.csv", index=False)

    tr = transitions_table(curve_tr + mode_tr, modes_df)
    tr.to_csv(run_dir / "transitions.csv", index=False)

    from .plot import plot_response

    title = (
        f"R0 = {R0:g}, L0 = {L0:.4g}, t = {sh.thickness:.3g}"
        + (f", R_in = {R_in:g}" if R_in is not None else "")
        + (_loading(scene.walls) if scene.walls is not None else "")
    )
    fig = plot_response(curves, tr, modes_df, title=title)
    fig.savefig(run_dir / "response.png", dpi=120)
    if pictures and kept:
        _write_pictures(run_dir / "pictures", kept, lat, core=R_in is not None)
    return modes_df


def _write_pictures(pic_dir: Path, kept: dict, lat, core: bool) -> None:
    """pictures/shell_<step>.png of the kept frames (k -> (step, L/L0, positions, FrameModes)), the
    old pictures there removed."""
    from .plot import plot_shell

    pic_dir.mkdir(exist_ok=True)
    for old in pic_dir.glob("shell_*.png"):
        old.unlink()
    for k, (step, xl, pos, fm) in sorted(kept.items()):
        fig = plot_shell(
            pos,
            lat,
            title=f"step {step}, L/L0 = {xl:.4f}: {_label(fm).replace(';', ' + ')}",
            center=(0.0, 0.0) if core else "centroid",
            regions=fm.regions,
        )
        fig.savefig(pic_dir / f"shell_{step:09d}.png", dpi=100)


def _loading(walls) -> str:
    """How the wall moved, for a figure's title: its speed, or the protocol that has none."""
    if walls.mode == "quasistatic":
        return ", quasistatic"
    return f", v = {walls.v:g}" + (" (adaptive: slowed or held)" if walls.mode == "adaptive" else "")
