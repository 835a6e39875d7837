"""A sweep file and its points: many scenes from one file, each named by the hash of its scene.

A sweep file (TOML) names a base scene and the axes to vary::

    [sweep]
    base = "../demo.toml"      # a scene file, relative to this file (optional)

    [base.run]                 # tables merged over the base file (or the whole
    steps = 20000              # base scene, inline, when there is no base file)

    [axes]                     # a grid: every combination of the values
    gap = [1.0, 2.0, 4.0]      # derived axis: core.R_in = shell.R0 - gap
    "shell.t" = [0.23, 2.3]    # any dotted scene key

    [[points]]                 # explicit points, run as well as the grid
    gap = 3.0
    "dynamics.seed" = 2

An axis is any dotted key of a scene (``core.R_in``, ``shell.t``,
``shell.ks``, ``walls.v``, ``shell.L0``, ``shell.plasticity``,
``dynamics.temperature``, ``dynamics.seed``, ...) or ``gap``, which sets
``core.R_in = shell.R0 - gap`` (after the other keys of the point, so a point
may vary R0 and gap together).  Unquoted dotted keys (``shell.t = [...]``)
work too.  A key that is no scene key fails the whole sweep at once; a bad
*value* (one that makes an invalid scene) fails its point alone.

Each point is a run folder ``DIR/<hash>`` named by :func:`scene_hash`, the
first 12 hex digits of the SHA-256 of the point's resolved scene (the content
of :func:`~omm_coreshell.model.scene.dump_scene`, read back and written canonically;
comments, ``[derived]`` and ``run.threads`` left out).  The same point is never
run twice, a changed point never takes an old folder.  Beside the run files
(see :mod:`omm_coreshell.run.folder`) a point folder holds ``point.json`` (its axis
values) and, if it failed, ``error.txt`` (the error's first line, then the
traceback).  A point whose values make no valid scene gets a folder
``invalid-<hash>`` holding only those two files.

Running the points is ``execute``; this module only reads sweep files and names points.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

# SECTIONS: the scene's tables and their classes, so that a table added to scenes is an axis at once
from ..model.scene import (
    GAP,
    SECTIONS,
    Scene,
    SceneError,
    TOMLDecodeError,
    apply_changes,
    dump_scene,
    parse_toml,
    read_toml,
    scene_from_dict,
)
from ..model.schema import SWEEP_TABLES

__all__ = [
    "SweepError",
    "Sweep",
    "Point",
    "load_sweep",
    "sweep_from_dict",
    "scene_hash",
    "canonical_scene",
    "GAP",
    "POINT_FILE",
    "ERROR_FILE",
    "LOCK_FILE",
]

POINT_FILE = "point.json"
ERROR_FILE = "error.txt"
LOCK_FILE = ".lock"
#: Scene keys that do not change what a point computes and so stay out of its hash (run.forces:
#: the compiled and the Custom forces have the same energies; sweeps hashed before it stay valid).
UNHASHED = (("run", "threads"), ("run", "forces"))
#: Scene keys hashed only away from their default: keys added later (core.friction, walls.friction),
#: so that the points hashed before them keep their names.
HASHED_IF_SET = (("core", "friction", 0.0), ("walls", "friction", 0.0))


class SweepError(ValueError):
    """A sweep file is malformed: an unknown key, an axis that is not a list, no base scene."""


# ---------------------------------------------------------------------------------------------
# The sweep file


@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    Parameters
    ----------
    params : dict
        The point's axis values as given (dotted key or ``gap`` -> value).
    scene : Scene or None
        The resolved Scene, or None when the values make no valid scene.
    name : str
        The run folder's name (:func:`scene_hash`, or ``invalid-<hash>``).
    error : str or None, default None
        The SceneError's message when ``scene`` is None.
    tables : dict or None, default None
        The scene's tables before validation (:func:`~omm_coreshell.model.schema.apply_changes`
        of the base and ``params``); None when building them failed.
    """

    params: dict
    scene: Scene | None
    name: str
    error: str | None = None
    tables: dict | None = None


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base scene as tables, the grid axes, the explicit points, and every point.

    Parameters
    ----------
    base : dict
        The base scene as tables (``[derived]`` left out), with the file's ``[base]`` tables merged in.
    axes : dict
        The grid axes: dotted key (or ``gap``) -> non-empty list of values.
    extra_points : list of dict
        The explicit ``[[points]]``, each flattened to dotted key -> value.
    points : list of Point, default []
        Every point resolved (grid first, in file order, then the list).
    text : str, default ""
        The sweep file's text.
    path : Path or None, default None
        The sweep file's path.
    """

    base: dict
    axes: dict
    extra_points: list
    points: list = field(default_factory=list)
    text: str = ""
    path: Path | None = None


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """{"shell": {"t": x}, "gap": y} -> {"shell.t": x, "gap": y} (unquoted dotted TOML keys)."""
    out = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            for sub, v in _flatten(value, where).items():
                out[f"{key}.{sub}"] = v
        else:
            out[key] = value
    return out


def _check_key(key: str, where: str) -> None:
    if key == GAP:
        return
    section, _, name = key.partition(".")
    if section not in SECTIONS or not name:
        raise SweepError(
            f"{where}.{key}: not a scene key; an axis is 'gap' or a dotted key "
            f"'<table>.<key>' with <table> one of {', '.join(SECTIONS)}"
        )
    known = {f.name for f in dataclasses.fields(SECTIONS[section])}
    if name not in known:
        raise SweepError(f"{where}.{key}: unknown key; the [{section}] keys are {', '.join(sorted(known))}")


def canonical_scene(scene: Scene) -> str:
    """The content of ``dump_scene(scene)`` as canonical JSON (sorted keys, no comments).

    Without ``[derived]`` (it follows from the rest), the keys of :data:`UNHASHED` and those of
    :data:`HASHED_IF_SET` at their defaults.

    Parameters
    ----------
    scene : Scene
        The resolved scene.

    Returns
    -------
    str
        Compact JSON (``separators=(",", ":")``, sorted keys) of the dumped scene.
    """
    data = parse_toml(dump_scene(scene))
    data.pop("derived", None)
    for section, key in UNHASHED:
        data.get(section, {}).pop(key, None)
    for section, key, default in HASHED_IF_SET:
        if data.get(section, {}).get(key) == default:
            data[section].pop(key)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def scene_hash(scene: Scene, n: int = 12) -> str:
    """First ``n`` hex digits of SHA-256(:func:`canonical_scene`): a point's folder name.

    Parameters
    ----------
    scene : Scene
        The resolved scene.
    n : int, default 12
        Number of hex digits kept.

    Returns
    -------
    str
        The hash prefix, ``n`` lowercase hex digits.
    """
    return hashlib.sha256(canonical_scene(scene).encode()).hexdigest()[:n]


def _resolve(base: dict, params: dict) -> Point:
    tables = None
    try:
        tables = apply_changes(base, params)
        scene = scene_from_dict(tables)
    except SceneError as exc:
        raw = json.dumps({"base": base, "params": params}, sort_keys=True, default=repr)
        name = "invalid-" + hashlib.sha256(raw.encode()).hexdigest()[:12]
        return Point(params=params, scene=None, name=name, error=f"SceneError: {exc}", tables=tables)
    return Point(params=params, scene=scene, name=scene_hash(scene), tables=tables)


def sweep_from_dict(
    data: Mapping[str, Any], root: str | Path = ".", text: str = "", path: Path | None = None
) -> Sweep:
    """Parse the tables of a sweep file.

    Parameters
    ----------
    data : Mapping
        The parsed TOML: ``[sweep]``, ``[base]``, ``[axes]`` and ``[[points]]`` (see the module docstring).
    root : str or Path, default "."
        Where a relative ``sweep.base`` is found.
    text : str, default ""
        The file's text, kept in :attr:`Sweep.text`.
    path : Path or None, default None
        The file's path, kept in :attr:`Sweep.path`.

    Returns
    -------
    Sweep
        The sweep with every point resolved; with no axes and no points, the base scene is the one point.

    Raises
    ------
    SweepError
        On an unknown table or key, an axis that is not a non-empty list, an unreadable base file, or a base
        without ``[shell]``.  A point whose values make no valid scene does not raise (its ``scene`` is None).
    """
    unknown = set(data) - SWEEP_TABLES
    if unknown:
        raise SweepError(
            f"unknown table(s) {', '.join(sorted(map(repr, unknown)))}; "
            "a sweep file has [sweep], [base], [axes] and [[points]]"
        )
    head = data.get("sweep", {})
    bad = set(head) - {"base", "description"}
    if bad:
        raise SweepError(f"sweep.{sorted(bad)[0]}: unknown key; the [sweep] keys are base, description")
    base: dict = {}
    if "base" in head:
        base_path = Path(root) / head["base"]
        try:
            base = read_toml(base_path)
        except SceneError as exc:
            raise SweepError(f"sweep.base: {exc}") from None
        base.pop("derived", None)  # a run's scene.toml may serve as a base
    over = data.get("base", {})
    for section, table in over.items():
        if not isinstance(table, Mapping):
            raise SweepError(f"base.{section}: expected a table, got {table!r}")
    base = apply_changes(base, over)
    base.pop("derived", None)
    if "shell" not in base:
        raise SweepError("base: no [shell] table; give sweep.base = 'scene.toml' or an inline [base.shell]")

    axes = _flatten(data.get("axes", {}), "axes")
    for key, values in axes.items():
        _check_key(key, "axes")
        if not isinstance(values, list) or not values:
            raise SweepError(f"axes.{key}: expected a non-empty list of values, got {values!r}")
    extra = []
    raw_points = data.get("points", [])
    if not isinstance(raw_points, list):
        raise SweepError("points: expected an array of tables ([[points]])")
    for i, p in enumerate(raw_points):
        if not isinstance(p, Mapping):
            raise SweepError(f"points[{i}]: expected a table, got {p!r}")
        flat = _flatten(p, f"points[{i}]")
        for key in flat:
            _check_key(key, f"points[{i}]")
        extra.append(flat)

    grid = []
    if axes:
        keys = list(axes)
        grid = [dict(zip(keys, combo)) for combo in itertools.product(*(axes[k] for k in keys))]
    if not grid and not extra:
        grid = [{}]  # no axes: the base scene is the one point
    points = [_resolve(base, p) for p in grid + extra]
    return Sweep(base=base, axes=axes, extra_points=extra, points=points, text=text, path=path)


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep file (TOML); see the module docstring for its tables.

    Parameters
    ----------
    path : str or Path
        The sweep file, or where no file is there the name of a shipped one (``"tiny"``,
        :func:`~omm_coreshell.model.shipped.find_sweep`); a relative ``sweep.base`` is found beside it.

    Returns
    -------
    Sweep
        The parsed sweep (:func:`sweep_from_dict`).

    Raises
    ------
    SweepError
        If the file is missing, is not valid TOML, or is malformed; the message starts with the path.
    """
    from ..model.shipped import find_sweep

    try:
        path = find_sweep(path)
    except FileNotFoundError as exc:
        raise SweepError(str(exc)) from None
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    except IsADirectoryError:
        raise SweepError(f"{path}: is a folder, not a sweep file") from None
    except OSError as exc:
        raise SweepError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise SweepError(f"{path}: is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = parse_toml(text)
    except TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML: {exc}") from None
    try:
        return sweep_from_dict(data, root=path.parent, text=text, path=path)
    except SweepError as exc:
        raise SweepError(f"{path}: {exc}") from None
