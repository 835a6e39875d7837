"""Scenes as files: TOML in and out, and the Markdown reference of every key.

A scene file has the tables ``[shell]``, ``[core]``, ``[walls]``, ``[dynamics]``, ``[run]`` and
``[release]`` (docs/scenes.md lists every key).  ``load_scene(path)`` reads a file into a
validated :class:`~omm_coreshell.model.schema.Scene`, and ``dump_scene(scene)`` writes the
resolved scene back (every default filled in, derived quantities such as ``kb`` in a
``[derived]`` table), which ``load_scene`` reads back to an equal scene.

What a scene is (its tables, their checks, :func:`~omm_coreshell.model.schema.replace` and
:func:`~omm_coreshell.model.schema.apply_changes`) is :mod:`omm_coreshell.model.schema`; its
public names are importable from here too, so that ``omm_coreshell.model.scene`` is the one
place a caller looks for scenes.

Bad input fails at once with a :class:`SceneError` that names the file, the key (``shell.t``)
and the reason.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

from .schema import *  # noqa: F403  (schema's public names, re-exported: see __all__)
from .schema import (
    SECTIONS,
    WCA_RANGE,
    Scene,
    SceneError,
    scene_from_dict,
    scene_to_dict,
)
from .schema import __all__ as _schema_all

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: The one TOML reader of the package (tomllib, or tomli before Python 3.11).
parse_toml = tomllib.loads
TOMLDecodeError = tomllib.TOMLDecodeError

#: Schema's public names (re-exported, see the module's docstring) and this module's own.
__all__ = [
    *_schema_all,
    "WCA_RANGE",
    "parse_toml",
    "TOMLDecodeError",
    "read_toml",
    "load_scene",
    "toml_value",
    "dump_scene",
    "reference_markdown",
]


def read_toml(path: str | Path) -> dict:
    """The tables of a TOML scene file, unvalidated.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    dict
        The parsed tables.

    Raises
    ------
    SceneError
        Naming the file, if it is absent, a folder, unreadable, not UTF-8 or not TOML.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a folder, not a scene file") from None
    except OSError as exc:  # no permission, an I/O error
        raise SceneError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise SceneError(
            f"{path}: is not UTF-8 text ({exc.reason} at byte {exc.start}); a scene file is TOML, UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None


def load_scene(path: str | Path) -> Scene:
    """Read a TOML scene file, or a shipped scene by name, into a validated Scene.

    Parameters
    ----------
    path : str or Path
        The TOML scene file; where no file is there, a bare name (``"demo"``) is the shipped scene of
        that name (:func:`~omm_coreshell.model.shipped.find_scene`).

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    SceneError
        If the file is absent (and no shipped scene has the name), not TOML, or not a valid scene (the
        message starts with the path).
    """
    from .shipped import find_scene

    try:
        path = find_scene(path)
    except FileNotFoundError as exc:
        raise SceneError(str(exc)) from None
    data = read_toml(path)
    try:
        return scene_from_dict(data)
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None


def toml_value(value: Any) -> str:
    """One value as TOML text.

    Parameters
    ----------
    value : bool, int, float or str
        The value.

    Returns
    -------
    str
        ``true``/``false``, the integer, ``repr`` of the float, or the string quoted and escaped.

    Raises
    ------
    TypeError
        For any other type.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {value!r} to TOML")


def dump_scene(scene: Scene) -> str:
    """The resolved scene as TOML text: every key, every default, and [derived].

    Each key is followed by a comment giving its meaning and unit.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    str
        The TOML text; :func:`load_scene` reads it back to an equal scene.
    """
    lines = [
        "# Resolved by omm_coreshell: every default filled in. Reduced LJ units.",
        "# [derived] is computed from the rest and checked when read back.",
        "",
    ]
    for name, table in scene_to_dict(scene, resolved=True).items():
        cls = SECTIONS.get(name)
        lines.append(f"[{name}]")
        docs = {f.name: f.metadata for f in fields(cls)} if cls else {}
        for key, value in table.items():
            meta = docs.get(key, {})
            comment = (
                f"  # {meta['doc']}" + (f" [{meta['unit']}]" if meta.get("unit") else "") if meta else ""
            )
            lines.append(f"{key} = {toml_value(value)}{comment}")
        lines.append("")
    return "\n".join(lines)


def reference_markdown() -> str:
    """Every scene key with its default, unit and meaning, as Markdown (docs/scenes.md).

    Returns
    -------
    str
        The Markdown text: per table, the first line of its class docstring and a table of its keys.
    """
    out = [
        "# Scene keys",
        "",
        "Generated from the scene's schema (`omm_coreshell/model/schema.py`) by "
        "`python -m omm_coreshell.model.scene > docs/scenes.md`;",
        "a test checks that it matches the code. Reduced Lennard-Jones units throughout.",
        "`[core]` and `[walls]` are optional: a scene without them has no force for them.",
    ]
    for name, cls in SECTIONS.items():
        out += [
            "",
            f"## [{name}]",
            "",
            (cls.__doc__ or "").strip().splitlines()[0],
            "",
            "| key | default | unit | meaning |",
            "|---|---|---|---|",
        ]
        for f in fields(cls):
            default = (
                "required"
                if f.default is dataclasses.MISSING
                else ("none" if f.default is None else toml_value(f.default))
            )
            doc = f.metadata["doc"].replace("|", "\\|")
            out.append(f"| `{f.name}` | {default} | {f.metadata.get('unit', '')} | {doc} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(reference_markdown(), end="")
