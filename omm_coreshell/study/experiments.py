"""Reproduce the study's experiments (docs/model.md) at four sizes: tiny, scaled, similar and full.

From the command line::

    omm-coreshell reproduce EXPERIMENT [--size tiny|scaled|similar|full] [--factor F] [--out DIR]
                                       [--publish DIR]
    omm-coreshell reproduce all --size scaled
    omm-coreshell reproduce list                     # experiments, sizes and their cost
    omm-coreshell reproduce EXPERIMENT --dry-run     # the scenes of a size, nothing run

The study is four modules, one role each: :mod:`.tables` (the study's scene and, per experiment
and size, its changes: sizes are data), :mod:`.scaling` (the scenes of an experiment at a size),
this module (running and the table of experiments, :data:`EXPERIMENTS`) and :mod:`.figures` (the
figures, on :mod:`omm_coreshell.analysis.plot`'s bare Figures); the tables the experiments write
come from :mod:`omm_coreshell.analysis.summaries`.

**Runs are shared.**  Every point of every experiment of one size is a point of one sweep
folder, ``OUT/runs/<hash>`` (omm_coreshell.sweep.execute, named by the hash of the resolved scene), so a
scene that two experiments need (the elastic reference of ``force_plastic`` is a point of
``force_curves``; a release starts from a compression of the force curves) is run once, and a
second call skips finished points and resumes unfinished ones.  Points run on Dask
(``run_sweep``): a local cluster of one worker by default (one run at a time, all cores), or any
cluster with ``--scheduler ADDRESS`` (full size).  ``OUT/<experiment>/points/`` links to the
experiment's point folders, so ``omm-coreshell collect`` and ``modemap`` work on it as on any
sweep folder.

Each experiment writes into ``OUT/<experiment>/`` its figure ``<experiment>.png`` and its tables
``<experiment>*.csv``; ``--publish DIR`` copies them there (docs/results/).  Reduced LJ units.
"""

from __future__ import annotations

import json
import os
import shutil
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pandas as pd

from ..analysis.summaries import force_summary, mode_onsets, transitions_with_force
from ..model.scene import load_scene
from ..sweep.execute import run_sweep
from ..sweep.spec import sweep_from_dict
from .figures import force_figure, mode_map_figure, release_figure, shell_montage
from .scaling import PointSpec, entry_of, points
from .tables import SAMPLING, STUDY

__all__ = [
    "Context",
    "Experiment",
    "EXPERIMENTS",
    "ORDER",
    "run_points",
    "analyze_point",
    "mode_map",
    "response",
    "force",
    "release",
    "run_experiment",
    "local_client",
]

# ---------------------------------------------------------------------------------------------
# Running


# ---------------------------------------------------------------------------------------------
# Running


@dataclass
class Context:
    """Where and how to run: the size, the output root, the Dask client or scheduler, the log.

    Parameters
    ----------
    size : str
        One of :data:`SIZES`.
    out : Path
        The output root.
    client : dask.distributed.Client, optional
        The Dask client to run on.
    scheduler : str, optional
        A Dask scheduler address or file (when there is no client).
    platform : str, optional
        OpenMM platform for every point.
    extra : dict, optional
        Dotted changes for every point.
    pictures : bool, default True
        Shell pictures in the response experiments.
    log : callable, optional
        Where progress lines go; default :func:`~omm_coreshell.sweep.execute.run_sweep`'s (its logger).
    factor : float, optional
        The similar size's scale factor.
    """

    size: str
    out: Path
    client: object = None
    scheduler: str | None = None
    platform: str | None = None
    extra: dict | None = None
    pictures: bool = True
    log: object = None
    factor: float | None = None

    @property
    def pool(self) -> Path:
        """The shared sweep folder, OUT/runs."""
        return self.out / "runs"

    def folder(self, name: str) -> Path:
        """OUT/<name>, made if missing.

        Parameters
        ----------
        name : str
            The experiment.

        Returns
        -------
        Path
            The folder.
        """
        d = self.out / name
        d.mkdir(parents=True, exist_ok=True)
        return d


def run_points(name: str, ctx: Context) -> list[tuple[PointSpec, Path]]:
    """Run (or skip, or resume) the points of an experiment in the shared sweep folder.

    The points are linked under OUT/<name>/points/ and listed in OUT/<name>/points.json.

    Parameters
    ----------
    name : str
        The experiment.
    ctx : Context
        Where and how to run.

    Returns
    -------
    list of tuple (PointSpec, Path)
        (spec, point folder) per point.

    Raises
    ------
    RuntimeError
        If any point failed, naming them.
    """
    specs = points(name, ctx.size, ctx.platform, ctx.extra, ctx.factor)
    sweep = sweep_from_dict({"base": STUDY, "points": [dict(p.changes) for p in specs]})
    results = run_sweep(
        sweep, ctx.pool, client=ctx.client, scheduler=ctx.scheduler, n_workers=1, progress=False, log=ctx.log
    )
    failed = [r for r in results if r["status"] == "failed"]
    if failed:
        raise RuntimeError(
            f"{name}: {len(failed)} point(s) failed: "
            + "; ".join(f"{r['name']} {r['params']}: {r['error']}" for r in failed)
        )
    links = ctx.folder(name) / "points"
    links.mkdir(exist_ok=True)
    out = []
    index = []
    for spec, p in zip(specs, sweep.points):
        folder = ctx.pool / p.name
        link = links / p.name
        if not link.exists():
            os.symlink(os.path.relpath(folder, links), link)
        out.append((spec, folder))
        index.append({"label": spec.label, "point": p.name, "changes": spec.changes})
    (ctx.folder(name) / "points.json").write_text(json.dumps(index, indent=1) + "\n")
    return out


def analyze_point(folder: Path, pictures: bool = True) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """(report, modes, transitions) of a point folder.

    analyze_run is called only when modes.csv is older than the trajectory or the report (or
    pictures are wanted and missing).

    Parameters
    ----------
    folder : Path
        The point's run folder.
    pictures : bool, default True
        Want the shell pictures.

    Returns
    -------
    report : DataFrame
        report.csv.
    modes : DataFrame
        modes.csv (an empty set of modes as "").
    transitions : DataFrame
        transitions.csv.
    """
    from ..analysis.pipeline import analyze_run

    modes_csv, tr_csv = folder / "modes.csv", folder / "transitions.csv"
    inputs = [folder / "trajectory.dcd", folder / "report.csv"]
    fresh = (
        modes_csv.exists()
        and tr_csv.exists()
        and all(modes_csv.stat().st_mtime >= f.stat().st_mtime for f in inputs)
    )
    if not fresh or (pictures and not (folder / "pictures").exists()):
        analyze_run(folder, pictures=pictures)
    report = pd.read_csv(folder / "report.csv")
    modes = pd.read_csv(modes_csv)
    modes["modes"] = modes["modes"].fillna("")
    return report, modes, pd.read_csv(tr_csv)


# ---------------------------------------------------------------------------------------------
# The four kinds of experiment: run the points, write the tables, draw the figure


def _save(name: str, ctx: Context, fig, tables: dict) -> dict:
    folder = ctx.folder(name)
    files = []
    png = folder / f"{name}.png"
    fig.savefig(png, dpi=110)
    files.append(png)
    for suffix, df in tables.items():
        path = folder / (f"{name}{'_' + suffix if suffix else ''}.csv")
        df.to_csv(path, index=False, float_format="%.10g")
        files.append(path)
    return {"name": name, "size": ctx.size, "files": files}


def _onsets(spec: PointSpec, folder: Path, modes: pd.DataFrame) -> pd.DataFrame:
    """mode_onsets of a point's modes.csv, with its label and point folder in front."""
    on = mode_onsets(modes)
    on.insert(0, "point", folder.name)
    on.insert(0, "label", spec.label)
    return on


def mode_map(name: str, ctx: Context, y: str, log_y: bool = False, title: str = "") -> dict:
    """A mode map: the modes' onsets of every point, and the map against L/L0 and ``y``.

    Parameters
    ----------
    name : str
        The experiment.
    ctx : Context
        Where and how to run.
    y : str
        The varied column ("gap", "ks").
    log_y : bool, default False
        A logarithmic y axis.
    title : str, default ""
        The map's title (the size is added).

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    from ..sweep.collect import collect

    rows = []
    for spec, d in run_points(name, ctx):
        _, modes, _ = analyze_point(d, pictures=False)
        rows.append(_onsets(spec, d, modes))
    summary = collect(ctx.folder(name) / "points", reanalyze=False)
    fig = mode_map_figure(summary, y=y, log_y=log_y, title=f"{title}, {ctx.size}")
    return _save(name, ctx, fig, {"": pd.concat(rows, ignore_index=True)})


def response(name: str, ctx: Context) -> dict:
    """A response: the four curves against L/L0 with the transitions, the onsets, the shells.

    Parameters
    ----------
    name : str
        The experiment (one point).
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    from ..analysis.plot import plot_response
    from ..analysis.response import response_curves

    ((spec, d),) = run_points(name, ctx)
    report, modes, tr = analyze_point(d, pictures=ctx.pictures)
    scene = load_scene(d / "scene.toml")
    sh = scene.shell
    curves = response_curves(report, sh.length, sh.R0, sh.thickness)
    title = (
        f"{name} ({ctx.size}): R0 = {sh.R0:g}, L0 = {sh.length:.4g}, t = {sh.thickness:g}, "
        f"R_in = {scene.core.R_in:g}, v = {scene.walls.v:g}"
    )
    fig = plot_response(curves, tr, modes, title=title)
    result = _save(
        name,
        ctx,
        fig,
        {"modes": mode_onsets(modes), "transitions": transitions_with_force(tr, report, curves)},
    )
    montage = shell_montage(d, tr, ctx.folder(name) / f"{name}_shells.png")
    if montage is not None:
        result["files"].append(montage)
    return result


def force(name: str, ctx: Context, groups: bool) -> dict:
    """Force curves: F against L0 - L of every point, the curve in numbers (force_summary).

    Parameters
    ----------
    name : str
        The experiment.
    ctx : Context
        Where and how to run.
    groups : bool
        One panel per varied variable (labels "<variable>: <value>"), each with the base curve.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    rows, curves, onsets = [], [], []
    for spec, d in run_points(name, ctx):
        report, modes, tr = analyze_point(d, pictures=False)
        sc = load_scene(d / "scene.toml")
        sh = sc.shell
        variable = spec.label.split(":")[0] if ":" in spec.label else "base"
        row = {
            "label": spec.label,
            "variable": variable,
            "point": d.name,
            "L0": sh.length,
            "R_in": sc.core.R_in,
            "v": sc.walls.v,
            "t": sh.thickness,
            "plasticity": sh.plasticity,
            **force_summary(report, tr, sh.length, sh.R0, sh.thickness, sh.ks),
        }
        on = _onsets(spec, d, modes)
        row["modes"] = " > ".join(f"{m} ({x:.3f})" for m, x in zip(on["mode"], on["L_first"]))
        rows.append(row)
        onsets.append(on)
        dL = sh.length - report["L"].to_numpy(float)
        curves.append((spec.label, variable, dL, report["F_wall"].to_numpy(float), tr))
    table = pd.DataFrame(rows)
    fig = force_figure(curves, table, groups, title=f"{name} ({ctx.size})")
    return _save(name, ctx, fig, {"": table, "modes": pd.concat(onsets, ignore_index=True)})


def release(name: str, ctx: Context) -> dict:
    """Releases: each point's compression released at each ``at`` of the size, recoil and relaxation.

    Parameters
    ----------
    name : str
        The experiment (its entry has "release": {"at", "time"}).
    ctx : Context
        Where and how to run.

    Returns
    -------
    dict
        {"name", "size", "files"}: the figure and tables written into OUT/<experiment>/.
    """
    from ..analysis.relaxation import analyze_release
    from ..run.folder import read_status
    from ..run.release import release_run

    entry = entry_of(name, ctx.size, ctx.factor)["release"]
    s = SAMPLING[ctx.size]
    rows, panels = [], []
    for spec, d in run_points(name, ctx):
        for at in entry["at"]:
            out = ctx.folder(name) / f"release_{d.name}_at{at:g}"
            if read_status(out)["status"] != "finished":
                dt = load_scene(d / "scene.toml").dynamics.dt
                release_run(
                    d,
                    at,
                    entry["time"],
                    out,
                    overwrite=True,
                    progress=False,
                    report_interval=max(1, round(s["release_report_dt"] / dt)),
                    trajectory_interval=max(1, round(s["release_frame_dt"] / dt)),
                )
            res = analyze_release(out)
            relax = pd.read_csv(out / "relax.csv")
            relax.insert(0, "at", at)
            relax.insert(0, "point", d.name)
            relax.insert(0, "label", spec.label)
            rows.append(relax)
            panels.append((f"{spec.label}, L/L0 = {at:g}", pd.read_csv(out / "report.csv"), res))
    fig = release_figure(panels, title=f"{name} ({ctx.size})")
    return _save(name, ctx, fig, {"": pd.concat(rows, ignore_index=True)})


# ---------------------------------------------------------------------------------------------
# The table of experiments


@dataclass(frozen=True)
class Experiment:
    """One of the study's experiments: its name, what it shows, its kind and the kind's options.

    Parameters
    ----------
    name : str
        The experiment's name (TABLE's key).
    doc : str
        What it shows.
    kind : callable
        :func:`mode_map`, :func:`response`, :func:`force` or :func:`release`:
        ``kind(name, ctx, **options) -> dict``.
    options : dict, default {}
        The kind's options.
    """

    name: str
    doc: str
    kind: Callable
    options: dict = field(default_factory=dict)

    def __call__(self, ctx: Context) -> dict:
        """Run, analyze and draw the experiment: {"name", "size", "files"} (OUT/<experiment>/)."""
        return self.kind(self.name, ctx, **self.options)


#: The experiments in order of cost at the scaled size, cheapest first (shared runs counted once).
EXPERIMENTS = {
    e.name: e
    for e in (
        Experiment(
            "release_elastic",
            "Release the elastic shell at L/L0 = at; recoil and E_tot/E_0 = a exp(-t/tau) + E_min.",
            release,
        ),
        Experiment("release_plastic", "The same with the study's plasticity (softening).", release),
        Experiment(
            "force_plastic",
            "F against L0 - L with the study's plasticity (softening), next to the same elastic shell.",
            force,
            {"groups": False},
        ),
        Experiment(
            "response_thin",
            "E_b/E_s, E_tot/E_0, F/F_0 and Y against L/L0 of the thin shell (study: R0 = 10, R_in = 9, "
            "L0 = 200).",
            response,
        ),
        Experiment(
            "response_thick",
            "The same for the thick shell (study: R0 = 20, R_in = 18, L0 = 300, t = 2.3).",
            response,
        ),
        Experiment(
            "force_curves",
            "F against L0 - L at R0 = 20, varying L0, R_in, v and t one at a time from the base.",
            force,
            {"groups": True},
        ),
        Experiment(
            "modemap_thin",
            "Mode against L/L0 and the gap, thin shell (t = 0.23).",
            mode_map,
            {"y": "gap", "title": "thin shell (t = 0.23)"},
        ),
        Experiment(
            "modemap_thick",
            "Mode against L/L0 and the gap, thick shell (t = 2.3).",
            mode_map,
            {"y": "gap", "title": "thick shell (t = 2.3)"},
        ),
        Experiment(
            "hardness",
            "Mode against L/L0 and ks at fixed t (R_in/R0 = 0.8).",
            mode_map,
            {"y": "ks", "log_y": True, "title": "hardness, thin shell"},
        ),
    )
}
#: The experiments' names, cheapest first.
ORDER = tuple(EXPERIMENTS)


def run_experiment(
    name: str,
    size: str = "scaled",
    out: str | Path | None = None,
    *,
    client=None,
    scheduler: str | None = None,
    platform: str | None = None,
    publish: str | Path | None = None,
    pictures: bool = True,
    extra: dict | None = None,
    log=None,
    factor: float | None = None,
) -> dict:
    """Run, analyze and draw one experiment.

    Parameters
    ----------
    name : str
        The experiment (one of :data:`ORDER`).
    size : str, default "scaled"
        One of :data:`SIZES`.
    out : str or Path, optional
        The output root; default ``runs/reproduce/<size>``.
    client : dask.distributed.Client, optional
        The Dask client to run on.
    scheduler : str, optional
        A Dask scheduler address or file.
    platform : str, optional
        OpenMM platform for every point.
    publish : str or Path, optional
        Copy the figure and tables here.
    pictures : bool, default True
        Shell pictures in the response experiments.
    extra : dict, optional
        Dotted changes for every point.
    log : callable, optional
        Where progress lines go; default :func:`~omm_coreshell.sweep.execute.run_sweep`'s (its logger).
    factor : float, optional
        The scale factor of the similar size (default SIMILAR's).

    Returns
    -------
    dict
        {"name", "size", "files", "wall_s"}: the files written and the wall-clock seconds taken.

    Raises
    ------
    KeyError
        For an unknown experiment.
    """
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(ORDER)}")
    ctx = Context(
        size,
        Path(out or f"runs/reproduce/{size}"),
        client=client,
        scheduler=scheduler,
        platform=platform,
        extra=extra,
        pictures=pictures,
        log=log,
        factor=factor,
    )
    t0 = _time.time()
    result = EXPERIMENTS[name](ctx)
    result["wall_s"] = _time.time() - t0
    if publish is not None:
        dest = Path(publish)
        dest.mkdir(parents=True, exist_ok=True)
        for f in result["files"]:
            shutil.copy2(f, dest / f.name)
    return result


@contextmanager
def local_client():
    """A Dask client on a local cluster of one worker process (a context manager).

    One run at a time, using every core: what every experiment of one call shares, so the cluster
    starts once; client and cluster are closed on exit.

    Yields
    ------
    distributed.Client
        The client.
    """
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
