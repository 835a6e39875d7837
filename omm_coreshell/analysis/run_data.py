"""A run folder as one object, for scripts and notebooks: ``omm_coreshell.open_run(DIR)``.

>>> run = open_run("runs/demo")                       # doctest: +SKIP
>>> run.status["status"], len(run.report), run.n_frames  # doctest: +SKIP
>>> ax = run.plot_report("F_wall")                     # doctest: +SKIP
>>> run.plot_unrolled(-1, ax=ax2)                      # doctest: +SKIP

Everything is read when first asked for, not when the folder is opened.  The report and the
trajectory are read again when their file has changed since (a run still going), so a notebook
cell that plots a running run shows its latest rows.  Plot methods draw on the ``ax`` given (or on
a new figure of their own, never pyplot's current one) and return it.

This module imports pandas, mdtraj and matplotlib only when they are used, so that
``import omm_coreshell`` stays light.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from ..model.scene import Scene
from ..run.folder import RunFolderError, frame_step, read_status, run_first_step
from ..run.integrity import read_report, read_run_scene, read_topology
from ..run.wall_track import report_track

__all__ = ["RunData", "open_run"]


def open_run(run_dir: str | Path) -> "RunData":
    """The run folder ``run_dir`` as a :class:`RunData`.

    Parameters
    ----------
    run_dir : str or Path
        The run folder; it must hold scene.toml.

    Returns
    -------
    RunData
        The folder, read lazily.

    Raises
    ------
    RunFolderError
        If ``run_dir`` has no scene.toml.
    """
    return RunData(run_dir)


class RunData:
    """A run folder (``omm-coreshell run --out DIR``, ``run_scene``, a sweep point).

    Parameters
    ----------
    run_dir : str or Path
        The folder; it must hold scene.toml (RunFolderError otherwise).

    Attributes
    ----------
    path : Path
        The folder.
    scene : Scene
        scene.toml.
    built : BuiltSystem
        Of the scene (its lattice, groups, rest angles), built once.
    status : dict
        status.json read now ({"status": "absent", ...} without one).
    report : pandas.DataFrame
        report.csv (one row per report, reduced units).
    trajectory : mdtraj.Trajectory
        Positions in nm = sigma.
    n_frames : int
        Frames in trajectory.dcd; frame k holds step ``steps[k]`` (``(k + 1) trajectory_interval`` for
        a compression run).
    modes : pandas.DataFrame
        modes.csv (analysis.pipeline.analyze_run).

    Raises
    ------
    RunFolderError
        If ``run_dir`` has no scene.toml.
    """

    def __init__(self, run_dir: str | Path):
        self.path = Path(run_dir)
        if not (self.path / "scene.toml").exists():
            raise RunFolderError(f"{self.path} is not a run folder (no scene.toml)")
        self._cache: dict = {}

    def __repr__(self) -> str:
        return f"RunData({str(self.path)!r})"

    # The folder's files ------------------------------------------------------------------------
    @cached_property
    def scene(self) -> Scene:
        """scene.toml, read once."""
        return read_run_scene(self.path)

    @cached_property
    def built(self):
        """The BuiltSystem of the scene (its lattice, groups, rest angles), built once."""
        from ..model.forces import build_system

        return build_system(self.scene)

    @property
    def status(self) -> dict:
        """status.json, read now ({"status": "absent", "step": 0, "message": ""} without one)."""
        return read_status(self.path)

    def _file(self, name: str) -> Path:
        path = self.path / name
        if not path.exists():
            raise RunFolderError(f"{self.path}: has no {name} (status: {self.status['status']})")
        return path

    def _fresh(self, name: str, read):
        """``read(path)``, cached until the file changes (its size or modification time)."""
        path = self._file(name)
        st = path.stat()
        key = (st.st_mtime_ns, st.st_size)
        hit = self._cache.get(name)
        if hit is None or hit[0] != key:
            hit = self._cache[name] = (key, read(path))
        return hit[1]

    @property
    def report(self):
        """report.csv as a pandas DataFrame (columns: README, "What a run writes")."""
        return self._fresh("report.csv", lambda p: read_report(self.path))

    @property
    def trajectory(self):
        """trajectory.dcd with topology.pdb as an mdtraj.Trajectory (nm, which is sigma)."""
        import mdtraj as md

        top = read_topology(self.path)
        from ..run.quiet import keep_off_stdout

        def load(path):
            with keep_off_stdout():
                return md.load(str(path), top=top)

        return self._fresh("trajectory.dcd", load)

    @property
    def n_frames(self) -> int:
        """Frames in trajectory.dcd (from its header); RunFolderError without the file."""
        from .pipeline import frame_count

        return frame_count(self._file("trajectory.dcd"))

    @property
    def steps(self) -> np.ndarray:
        """The step of each trajectory frame, shape=(n_frames,) (folder.frame_step: from the frame's
        index and the run, a release's first step included)."""
        first = run_first_step(self.path)
        interval = self.scene.run.trajectory_interval
        return np.array([frame_step(k, interval, first) for k in range(self.n_frames)], dtype=np.int64)

    def positions(self, frame: int = -1) -> np.ndarray:
        """Bead positions of trajectory frame ``frame``.

        Parameters
        ----------
        frame : int, default -1
            Frame index; negative counts from the end.

        Returns
        -------
        ndarray, shape (n_beads, 3)
            Bead positions in sigma, float64.

        Raises
        ------
        IndexError
            If the trajectory has no such frame.
        """
        n = self.n_frames
        k = frame + n if frame < 0 else frame
        if not 0 <= k < n:
            raise IndexError(f"frame {frame} out of range: the trajectory has {n} frames")
        if "trajectory.dcd" in self._cache:
            return self.trajectory.xyz[k].astype(float)
        import mdtraj as md

        from ..run.quiet import keep_off_stdout

        with keep_off_stdout():
            x = md.load_frame(str(self._file("trajectory.dcd")), k, top=str(self._file("topology.pdb")))
        return x.xyz[0].astype(float)

    def L_over_L0(self, frame: int = -1) -> float:
        """L/L0 at trajectory frame ``frame``: report.csv's value at its step, else between its rows
        (L0 + v t for a steady wall; the rows interpolated for a quasistatic or adaptive one).

        Parameters
        ----------
        frame : int, default -1
            Frame index; negative counts from the end.

        Returns
        -------
        float
            L/L0.
        """
        return report_track(self.scene, self.report)(int(self.steps[frame]))

    # Modes -------------------------------------------------------------------------------------
    def modes_up_to_date(self) -> bool:
        """Whether modes.csv exists and is newer than the trajectory and the report it was read from.

        Returns
        -------
        bool
            True if modes.csv is no older than trajectory.dcd, report.csv and scene.toml (those present).
        """
        modes = self.path / "modes.csv"
        if not modes.exists():
            return False
        t = modes.stat().st_mtime_ns
        return all(
            not (self.path / f).exists() or (self.path / f).stat().st_mtime_ns <= t
            for f in ("trajectory.dcd", "report.csv", "scene.toml")
        )

    @property
    def modes(self):
        """modes.csv as a DataFrame: read if it is up to date (:meth:`modes_up_to_date`; as it was
        analyzed, ``--every`` included), otherwise computed with analysis.pipeline.analyze_run
        (every frame, no pictures), which writes it (and transitions.csv, response.png) into the
        folder for the next time."""
        import pandas as pd

        if not self.modes_up_to_date():
            from .pipeline import analyze_run

            analyze_run(self.path, pictures=False)
            self._cache.pop("modes.csv", None)
        return self._fresh("modes.csv", pd.read_csv)

    # Plots (freud style: they take an ax and return it) -----------------------------------------
    def plot_report(self, y: str = "F_wall", ax=None, x: str | None = None, **kwargs):
        """Column ``y`` of report.csv against L/L0 (against time without walls), or against column ``x``.

        A compression's L/L0 axis runs from 1 down.

        Parameters
        ----------
        y : str, default "F_wall"
            The column drawn.
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new bare Figure's Axes.
        x : str, optional
            The column along x; default L_over_L0 (time without walls).
        **kwargs
            Go to ``ax.plot``.

        Returns
        -------
        matplotlib.axes.Axes
            The Axes drawn on.

        Raises
        ------
        KeyError
            If report.csv has no column ``y``.
        """
        from .plot import new_figure

        rows = self.report
        if y not in rows.columns:
            raise KeyError(f"report.csv has no column {y!r}; it has {', '.join(rows.columns)}")
        if x is None:
            x = "L_over_L0" if self.scene.walls is not None else "time"
        if ax is None:
            ax = new_figure().subplots()
        ax.plot(rows[x], rows[y], **kwargs)
        ax.set_xlabel({"L_over_L0": "$L/L_0$", "time": r"time ($\tau$)"}.get(x, x))
        ax.set_ylabel(y)
        if x == "L_over_L0" and self.scene.walls is not None and self.scene.walls.v < 0:
            lo, hi = ax.get_xlim()
            if lo < hi:
                ax.set_xlim(hi, lo)  # compression runs left to right
        return ax

    def _center(self):
        return (0.0, 0.0) if self.scene.core is not None else "centroid"

    def plot_shell(self, frame: int = -1, ax=None, **kwargs):
        """The shell of trajectory frame ``frame`` in 3D, its triangles coloured by r - R0 (sigma).

        Parameters
        ----------
        frame : int, default -1
            Frame index; negative counts from the end.
        ax : mpl_toolkits.mplot3d.Axes3D, optional
            Must be a 3D Axes (``fig.add_subplot(projection="3d")``); default a new one.
        **kwargs
            Go to analysis.plot.plot_shell_3d (vmax, cmap).

        Returns
        -------
        mpl_toolkits.mplot3d.Axes3D
            The Axes drawn on.
        """
        from .plot import new_figure, plot_shell_3d

        if ax is None:
            ax = new_figure().add_subplot(projection="3d")
        ax, _ = plot_shell_3d(
            self.positions(frame), self.built.lattice, ax=ax, center=self._center(), **kwargs
        )
        return ax

    def plot_unrolled(self, frame: int = -1, ax=None, **kwargs):
        """The unrolled shell of trajectory frame ``frame``: azimuth against z, coloured by r - R0 (sigma).

        Parameters
        ----------
        frame : int, default -1
            Frame index; negative counts from the end.
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new bare Figure's Axes.
        **kwargs
            Go to analysis.plot.plot_unrolled (vmax, cmap, regions).

        Returns
        -------
        matplotlib.axes.Axes
            The Axes drawn on.
        """
        from .plot import new_figure, plot_unrolled

        if ax is None:
            ax = new_figure().subplots()
        ax, _ = plot_unrolled(
            self.positions(frame), self.built.lattice, ax=ax, center=self._center(), **kwargs
        )
        return ax
