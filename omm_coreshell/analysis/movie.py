"""An animation of the compression: the shell picture (plot.plot_shell) frame by frame,
with the force curve F(L/L0) and a marker at the current frame.

GIF through matplotlib's PillowWriter (Pillow comes with matplotlib: no system
package needed); MP4 through FFMpegWriter where an ``ffmpeg`` executable is on
the PATH.  Frames are streamed from the trajectory (mdtraj.iterload) and
written one at a time, so memory stays flat.  The colour scale (radial
displacement, sigma) is fixed for the whole movie from the last frame, so
colours compare across frames.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from ..model.forces import lattice_of
from ..run.integrity import read_report, read_run_scene
from ..run.ownership import check_output_file
from .modes import detect_modes
from .pipeline import frame_count, iter_frames
from .plot import new_figure, plot_shell_3d, plot_unrolled
from .shape import lattice_coordinates

__all__ = ["make_movie", "ffmpeg_available"]


def ffmpeg_available() -> bool:
    """Whether an ``ffmpeg`` executable is on the PATH (needed for MP4).

    Returns
    -------
    bool
        True if ``ffmpeg`` is found.
    """
    return shutil.which("ffmpeg") is not None


def make_movie(
    run_dir: str | Path,
    out: str | Path | None = None,
    every: int = 1,
    fps: int = 8,
    fmt: str = "auto",
    dpi: int = 80,
    progress: bool = False,
    label_modes: bool = True,
) -> Path:
    """Render the run's trajectory to ``out`` (default ``DIR/compression.gif`` or ``.mp4``).

    Each frame shows the shell in 3D, unrolled (coloured by radial displacement, sigma; the colour scale
    is the 99th percentile of |w| in the last frame, at least 0.05) and the force curve F(L/L0) up to
    the frame.

    Parameters
    ----------
    run_dir : str or Path
        The run folder (scene.toml, report.csv, trajectory.dcd, topology.pdb).
    out : str or Path, optional
        The file written; default ``DIR/compression.gif`` or ``.mp4``.
    every : int, default 1
        Use every n-th frame.
    fps : int, default 8
        Frames per second of the movie.
    fmt : str, default "auto"
        "gif", "mp4" or "auto" (mp4 where ffmpeg exists, else gif).
    dpi : int, default 80
        Resolution of the frames.
    progress : bool, default False
        Show a progress bar.
    label_modes : bool, default True
        Classify each frame (:func:`omm_coreshell.analysis.modes.detect_modes`), show the modes in the
        title and mark their regions (brackets beside the unrolled shell).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ValueError
        If ``fmt`` is not "gif", "mp4" or "auto".
    RuntimeError
        If MP4 is asked for without ffmpeg, or the trajectory holds no frames.
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter
    from tqdm.auto import tqdm

    run_dir = Path(run_dir)
    if fmt == "auto":
        fmt = "mp4" if ffmpeg_available() else "gif"
    if fmt not in ("gif", "mp4"):
        raise ValueError(f"fmt must be 'gif', 'mp4' or 'auto', got {fmt!r}")
    if fmt == "mp4" and not ffmpeg_available():
        raise RuntimeError("MP4 needs an ffmpeg executable on the PATH; use fmt='gif'")
    out = check_output_file(out if out is not None else run_dir / f"compression.{fmt}", run_dir)
    scene = read_run_scene(run_dir)
    lat = lattice_of(scene)
    R_in = scene.core.R_in if scene.core is not None else None
    center = (0.0, 0.0) if R_in is not None else "centroid"
    report = read_report(run_dir)
    n = frame_count(run_dir / "trajectory.dcd")
    if n == 0:
        raise RuntimeError(f"{run_dir / 'trajectory.dcd'} holds no frames")
    last = None
    for _, _, pos in iter_frames(run_dir, every=max(n - 1, 1)):
        last = pos
    vmax = max(float(np.percentile(np.abs(lattice_coordinates(last, lat, center=center).w), 99)), 0.05)

    writer = PillowWriter(fps=fps) if fmt == "gif" else FFMpegWriter(fps=fps)
    fig = new_figure(figsize=(12, 4.6))
    gs = fig.add_gridspec(
        1, 3, width_ratios=(0.8, 1.2, 1.0), wspace=0.4, left=0.0, right=0.97, bottom=0.13, top=0.88
    )
    x_all = report["L_over_L0"].to_numpy(float)
    F_all = report["F_wall"].to_numpy(float)
    lo_z = -1.0
    hi_z = scene.shell.length + 1.0
    bar = tqdm(total=len(range(0, n, every)), unit="frame", disable=not progress, desc="movie")
    with writer.saving(fig, str(out), dpi):
        for k, step, pos in iter_frames(run_dir, every):
            fig.clf()
            gs = fig.add_gridspec(
                1, 3, width_ratios=(0.8, 1.2, 1.0), wspace=0.4, left=0.0, right=0.97, bottom=0.13, top=0.88
            )
            ax3 = fig.add_subplot(gs[0], projection="3d")
            plot_shell_3d(pos, lat, ax=ax3, vmax=vmax, center=center)
            ax3.set_zlim(lo_z, hi_z)
            ax2 = fig.add_subplot(gs[1])
            fm = (
                detect_modes(pos, lat, scene.shell.R0, R_in, t=scene.shell.thickness) if label_modes else None
            )
            plot_unrolled(pos, lat, ax=ax2, vmax=vmax, center=center, regions=fm.regions if fm else None)
            ax2.set_ylim(lo_z, hi_z)
            axf = fig.add_subplot(gs[2])
            axf.plot(x_all, F_all, color="0.7", lw=0.8)
            seen = report["step"].to_numpy() <= step
            axf.plot(x_all[seen], F_all[seen], color="k", lw=0.9)
            if seen.any():
                axf.plot(x_all[seen][-1], F_all[seen][-1], "o", color="tab:red", ms=4)
            axf.set_xlabel(r"$L/L_0$")
            axf.set_ylabel(r"$F$ ($\epsilon/\sigma$)")
            if not axf.xaxis_inverted():
                axf.invert_xaxis()
            xl = x_all[seen][-1] if seen.any() else 1.0
            title = f"step {step}   L/L0 = {xl:.4f}"
            if fm is not None:
                title += "   " + fm.label().replace(";", " + ")
            fig.suptitle(title, fontsize=10)
            writer.grab_frame()
            bar.update(1)
    bar.close()
    return out
