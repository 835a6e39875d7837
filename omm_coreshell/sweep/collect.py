"""Aggregation: one tidy table of a sweep folder (``omm-coreshell collect DIR``).

:func:`collect` reads every point folder of ``DIR`` (each holds a ``point.json``)
and writes ``DIR/summary.parquet`` and ``DIR/summary.csv``: one row per point
and analyzed frame, with the columns

- ``point``, ``status`` (finished, failed, running, interrupted, stopped, absent), ``error``
  (the first line of a failed point's error, else empty);
- the point's parameters, read from its resolved scene.toml: ``R0``, ``L0``
  (as requested), ``L0_built`` (the built length, which L/L0 divides by),
  ``t``, ``kb``, ``ks``, ``R_in``, ``gap`` (R0 - R_in), ``v``, ``plasticity``,
  ``temperature``, ``seed``, ``dt``, ``n_beads``; and any other swept key under
  its dotted name (``walls.target``);
- ``step``, ``time``, ``L``, ``L_over_L0``, ``L_shell``, the energies
  ``E_stretch`` ... ``E_total`` (epsilon), ``F_wall``, ``F_wall_fixed``
  (epsilon/sigma) and ``temperature_kinetic`` (report.csv's ``temperature``,
  renamed so as not to clash with the thermostat's);
- ``modes`` (the set of modes, ';'-separated), ``n_sagging`` and whatever else
  the mode analysis gives per frame.

Rows are the analyzed frames of ``omm_coreshell.analysis.pipeline.analyze_run(run_dir)``
(modes.csv), joined with report.csv at the same step (or the nearest one).
Without the mode analysis (the module missing, or ``analysis=False``) the rows
are report.csv's, and ``modes`` and ``n_sagging`` are empty.  A point with no
rows (it failed before its first report, or its values made no scene) has one
row of parameters, status and error.  Rows are sorted by point and step.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from .execute import point_error, point_status
from .spec import GAP, POINT_FILE

__all__ = ["collect", "point_table", "point_parameters", "PARAM_COLUMNS", "MODE_COLUMNS", "SUMMARY_FILES"]

#: Friendly parameter columns: name -> dotted scene key.
PARAM_COLUMNS = {
    "R0": "shell.R0",
    "L0": "shell.L0",
    "t": "shell.t",
    "kb": "shell.kb",
    "ks": "shell.ks",
    "R_in": "core.R_in",
    "gap": GAP,
    "v": "walls.v",
    "plasticity": "shell.plasticity",
    "temperature": "dynamics.temperature",
    "seed": "dynamics.seed",
    "dt": "dynamics.dt",
}
MODE_COLUMNS = ("modes", "n_sagging")
SUMMARY_FILES = ("summary.parquet", "summary.csv")
_HEAD = ("point", "status", "error")
_INT_COLUMNS = ("step", "seed", "n_beads")


def point_parameters(folder: str | Path) -> dict:
    """The parameters of one point folder.

    The friendly columns of :data:`PARAM_COLUMNS`, ``L0_built`` and ``n_beads``, and every swept key of
    point.json not among them (by its dotted name).  Read from scene.toml when the point has one, else
    from point.json's values (its ``tables`` and ``params``, unvalidated; ``gap`` then is R0 - R_in when
    both are given and numeric).

    Parameters
    ----------
    folder : str or Path
        The point folder; it holds ``point.json``.

    Returns
    -------
    dict
        Column name -> value.  Lengths in sigma (``R0``, ``L0``, ``L0_built``, ``t``, ``R_in``, ``gap``),
        ``v`` in sigma/tau, ``kb`` in epsilon/rad^2, ``ks`` in epsilon/sigma^2, ``dt`` in tau; NaN for
        ``R_in``, ``gap``, ``v`` when the scene has no core or walls.
    """
    from ..model.scene import load_scene

    folder = Path(folder)
    info = json.loads((folder / POINT_FILE).read_text())
    params = dict(info.get("params", {}))
    out: dict = {}
    if (folder / "scene.toml").exists():
        scene = load_scene(folder / "scene.toml")
        s, d = scene.shell, scene.dynamics
        out.update(
            R0=s.R0,
            L0=s.L0,
            t=s.thickness,
            kb=s.bending_stiffness,
            ks=s.ks,
            R_in=scene.core.R_in if scene.core else math.nan,
            gap=scene.gap if scene.gap is not None else math.nan,
            v=scene.walls.v if scene.walls else math.nan,
            plasticity=s.plasticity,
            temperature=d.temperature,
            seed=d.seed,
            dt=d.dt,
            L0_built=s.length,
            n_beads=s.n_beads,
        )
        for key in params:
            if key in PARAM_COLUMNS.values():
                continue
            section, name = key.split(".", 1)
            part = getattr(scene, section)
            out[key] = getattr(part, name) if part is not None else None
    else:  # no scene: the values as given (the bad one among them), unvalidated
        friendly = {v: k for k, v in PARAM_COLUMNS.items()}
        tables = info.get("tables") or {}
        for key in PARAM_COLUMNS.values():
            section, _, name = key.partition(".")
            if name and name in tables.get(section, {}):
                out[friendly[key]] = tables[section][name]
        for key, value in params.items():
            out[friendly.get(key, key)] = value
        if "R0" in out and "R_in" in out and "gap" not in out:
            try:
                out["gap"] = float(out["R0"]) - float(out["R_in"])
            except (TypeError, ValueError):
                pass
    return out


def _analysis_function(analysis, reanalyze: bool = False) -> Callable | None:
    if callable(analysis):
        return analysis
    if not analysis:
        return None
    try:
        from ..analysis.pipeline import analyze_run  # imported only when collecting with modes
    except ImportError:
        return None

    def analyze(folder: Path) -> pd.DataFrame:
        """modes.csv if it is newer than the trajectory and the report, else a fresh analysis
        (without pictures: a sweep has many points)."""
        cached = folder / "modes.csv"
        inputs = [folder / "trajectory.dcd", folder / "report.csv"]
        if (
            not reanalyze
            and cached.exists()
            and all(cached.stat().st_mtime >= f.stat().st_mtime for f in inputs if f.exists())
        ):
            df = pd.read_csv(cached)
        else:
            df = analyze_run(folder, pictures=False)
        if "modes" in df:
            df["modes"] = df["modes"].fillna("")  # analyzed: an empty set, not a missing one
        return df

    return analyze


def _report(folder: Path) -> pd.DataFrame | None:
    path = folder / "report.csv"
    if not path.exists() or path.stat().st_size == 0:
        return None
    df = pd.read_csv(path)
    return df.rename(columns={"temperature": "temperature_kinetic"})


def _frames(folder: Path, report: pd.DataFrame | None, analyze: Callable | None) -> pd.DataFrame | None:
    """The rows of one point: analyzed frames joined with report rows, or report rows alone."""
    if analyze is None or report is None or not (folder / "trajectory.dcd").exists():
        if report is not None:
            report = report.copy()
            for col in MODE_COLUMNS:
                report[col] = None
        return report
    try:
        modes = analyze(folder)
    except Exception as exc:  # noqa: BLE001 - one point's analysis must not stop the table
        warnings.warn(
            f"{folder.name}: mode analysis failed ({type(exc).__name__}: {exc}); its rows have no modes",
            stacklevel=3,
        )
        return _frames(folder, report, None)
    if modes is None or len(modes) == 0:
        return _frames(folder, report, None)
    modes = modes.copy()
    modes["step"] = modes["step"].astype(np.int64)
    extra = [c for c in modes.columns if c not in report.columns or c == "step"]
    modes = modes[extra].sort_values("step")
    rep = report.sort_values("step")
    rep["step"] = rep["step"].astype(np.int64)
    merged = pd.merge_asof(modes, rep, on="step", direction="nearest")
    for col in MODE_COLUMNS:
        if col not in merged:
            merged[col] = None
    return merged


def point_table(
    folder: str | Path, analysis: bool | Callable = True, reanalyze: bool = False
) -> pd.DataFrame:
    """The rows of one point folder (see the module docstring), unsorted columns.

    Parameters
    ----------
    folder : str or Path
        The point folder.
    analysis : bool or callable, default True
        As in :func:`collect`.
    reanalyze : bool, default False
        Analyze again even when the point's modes.csv is up to date.

    Returns
    -------
    DataFrame
        ``point``, ``status``, ``error`` and the parameters (:func:`point_parameters`) repeated on every
        row, then the frame columns; one row with ``step`` NaN when the point has no rows.
    """
    folder = Path(folder)
    analyze = _analysis_function(analysis, reanalyze)
    head = {"point": folder.name, "status": point_status(folder), "error": ""}
    if head["status"] == "failed":
        head["error"] = point_error(folder)
    head.update(point_parameters(folder))
    rows = _frames(folder, _report(folder), analyze)
    if rows is None or len(rows) == 0:
        rows = pd.DataFrame({"step": [np.nan]})
        for col in MODE_COLUMNS:
            rows[col] = None
    front = pd.DataFrame({k: [v] * len(rows) for k, v in head.items()})
    return pd.concat([front, rows.reset_index(drop=True)], axis=1)


def collect(
    out: str | Path,
    *,
    analysis: bool | Callable = True,
    reanalyze: bool = False,
    write: bool = True,
    client=None,
) -> pd.DataFrame:
    """Tabulate every point folder of the sweep folder ``out`` (see the module docstring).

    Parameters
    ----------
    out : str or Path
        The sweep folder; its points are the subfolders holding ``point.json``.
    analysis : bool or callable, default True
        True uses :func:`omm_coreshell.analysis.pipeline.analyze_run` when it can be imported (without
        pictures), False skips the mode analysis, a callable ``f(run_dir) -> DataFrame`` (columns step,
        modes, n_sagging, ...) replaces it.
    reanalyze : bool, default False
        A point's modes.csv is reused while it is newer than its trajectory and report, unless
        ``reanalyze``.
    write : bool, default True
        Save ``out/summary.parquet`` and ``out/summary.csv``.
    client : dask.distributed.Client, optional
        With a Dask ``client`` the points are analyzed on its workers, in parallel.

    Returns
    -------
    DataFrame
        The table: ``point``, ``status``, ``error``, the parameters, the frame columns, then ``modes`` and
        ``n_sagging``; sorted by point and step.

    Raises
    ------
    FileNotFoundError
        If ``out`` holds no sweep points.
    """
    out = Path(out)
    folders = sorted(p.parent for p in out.glob(f"*/{POINT_FILE}"))
    if not folders:
        raise FileNotFoundError(f"{out}: holds no sweep points (no */{POINT_FILE})")
    if client is None:
        tables = [point_table(f, analysis, reanalyze) for f in folders]
    else:
        futures = [client.submit(point_table, str(f), analysis, reanalyze, pure=False) for f in folders]
        tables = client.gather(futures)
    df = pd.concat(tables, ignore_index=True, sort=False)
    params = [c for c in df.columns if c not in _HEAD and c in _param_order(tables)]
    rest = [c for c in df.columns if c not in _HEAD and c not in params and c not in MODE_COLUMNS]
    df = df[list(_HEAD) + params + rest + list(MODE_COLUMNS)]
    for col in _INT_COLUMNS:  # integers stay integers next to a point without rows
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce").astype("Int64")
    df = df.sort_values(["point", "step"], kind="stable", na_position="first").reset_index(drop=True)
    if write:
        df.to_parquet(out / "summary.parquet", index=False)
        df.to_csv(out / "summary.csv", index=False)
    return df


def _param_order(tables) -> list[str]:
    names = list(PARAM_COLUMNS) + ["L0_built", "n_beads"]
    for t in tables:
        for c in t.columns:
            if "." in c and c not in names:
                names.append(c)
    return names
