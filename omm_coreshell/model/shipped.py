"""The scenes shipped with the package: list them, find one by name, copy one out for editing.

The repository's ``systems/`` folder is their source; the install (wheel or ``pip install -e .``)
copies it into the package as ``omm_coreshell/systems/`` (CMakeLists.txt's ``install(DIRECTORY)``),
so they are there wherever the package is installed (:func:`shipped_folder`).  A scene is named
by its file's stem (``systems/demo.toml`` is ``demo``); the sweep files of ``systems/sweeps/`` are
shipped beside them, named the same way (``tiny``; :func:`shipped_sweeps`, :func:`find_sweep`).

>>> from omm_coreshell.model.shipped import shipped_scenes
>>> "demo" in shipped_scenes()
True

:func:`~omm_coreshell.model.scene.load_scene` (and :func:`~omm_coreshell.sweep.spec.load_sweep`) take a
name as well as a path: a file that exists is read as ever; otherwise a bare name (no folder, with or
without ``.toml``) is looked up here.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

__all__ = [
    "shipped_folder",
    "shipped_scenes",
    "shipped_sweeps",
    "scene_summary",
    "find_scene",
    "find_sweep",
    "copy_scene",
]

#: The package folder holding the shipped scenes (the repository's systems/).
FOLDER = "systems"


def shipped_folder() -> Path:
    """The folder of the shipped scenes.

    Returns
    -------
    Path
        Where the package runs from a source tree (an editable install, ``pip install -e .``): that
        tree's ``systems/``, so that an edit there is seen at once.  Otherwise (a wheel, ``pip install
        .``): ``omm_coreshell/systems`` of the install, the copy CMakeLists.txt's ``install(DIRECTORY)``
        put there (an editable install gets that copy too, beside the compiled plugin).

    Raises
    ------
    FileNotFoundError
        If neither is there (a source tree that is not a checkout of the whole repository, on
        ``sys.path`` without an install).
    """
    root = sys.modules[__name__.split(".")[0]]  # the package, imported before any of its modules
    package = Path(root.__file__).resolve().parent
    source = package.parent / FOLDER
    if (package.parent / "pyproject.toml").is_file() and source.is_dir():
        return source
    installed = [Path(p) / FOLDER for p in root.__path__]
    for folder in installed:
        if folder.is_dir():
            return folder
    raise FileNotFoundError(
        "the shipped scenes are not installed (looked in " + ", ".join(map(str, [source, *installed])) + "); "
        "install the package (pip install omm_coreshell, or pip install -e . in its source tree)"
    )


def shipped_scenes() -> dict[str, Path]:
    """The shipped scenes by name, in name order.

    Returns
    -------
    dict
        Name (the file's stem) -> the file.
    """
    return {p.stem: p for p in sorted(shipped_folder().glob("*.toml"))}


def shipped_sweeps() -> dict[str, Path]:
    """The shipped sweep files (``systems/sweeps/``) by name, in name order.

    Returns
    -------
    dict
        Name (the file's stem) -> the file.
    """
    return {p.stem: p for p in sorted((shipped_folder() / "sweeps").glob("*.toml"))}


def scene_summary(path: str | Path) -> str:
    """The first sentence of a scene file's leading comment (its description).

    Parameters
    ----------
    path : str or Path
        A scene file.

    Returns
    -------
    str
        The comment lines before the first table, joined, up to the first ". " (or all of it); empty
        when the file starts with no comment.
    """
    words = []
    for line in Path(path).read_text().splitlines():
        if not line.startswith("#"):
            break
        words.append(line.lstrip("#").strip())
    text = " ".join(w for w in words if w)
    end = text.find(". ")
    return text if end < 0 else text[: end + 1]


def find_scene(scene: str | Path) -> Path:
    """The file of a scene given by path or by the name of a shipped scene.

    Parameters
    ----------
    scene : str or Path
        A path (used as it is wherever a file is there), or the name of a shipped scene (a bare name,
        with or without ``.toml``).

    Returns
    -------
    Path
        The file.

    Raises
    ------
    FileNotFoundError
        If there is no such file and no shipped scene of that name; the message lists the shipped
        scenes.
    """
    return _find(scene, "scene", shipped_scenes, "omm-coreshell scenes lists them")


def find_sweep(sweep: str | Path) -> Path:
    """The file of a sweep given by path or by the name of a shipped sweep file (``tiny``).

    Parameters
    ----------
    sweep : str or Path
        A path (used as it is wherever a file is there), or the name of a shipped sweep file.

    Returns
    -------
    Path
        The file.

    Raises
    ------
    FileNotFoundError
        If there is no such file and no shipped sweep of that name; the message lists them.
    """
    return _find(sweep, "sweep", shipped_sweeps, "omm-coreshell scenes lists them too")


def _find(given: str | Path, kind: str, shipped_of, hint: str) -> Path:
    path = Path(given)
    if path.exists() or path.parent != Path("."):
        return path
    name = path.name[: -len(".toml")] if path.name.endswith(".toml") else path.name
    try:
        shipped = shipped_of()
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{given}: no such {kind} file, and {exc}") from None
    if name in shipped:
        return shipped[name]
    raise FileNotFoundError(
        f"{given}: no such {kind} file, and no shipped {kind} of that name; shipped: {', '.join(shipped)} "
        f"({hint})"
    )


def copy_scene(name: str, dest: str | Path = ".", *, overwrite: bool = False) -> Path:
    """Write a shipped scene out for editing.

    Parameters
    ----------
    name : str
        The shipped scene's name (``demo``), with or without ``.toml``.
    dest : str or Path, default "."
        A folder (the file keeps its name there) or the file to write.
    overwrite : bool, default False
        Replace a file that is there.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    FileNotFoundError
        If there is no shipped scene of that name.
    FileExistsError
        If the file is there and ``overwrite`` is False.
    """
    name = name[: -len(".toml")] if name.endswith(".toml") else name
    shipped = shipped_scenes()
    if name not in shipped:
        raise FileNotFoundError(f"no shipped scene {name!r}; shipped: {', '.join(shipped)}")
    dest = Path(dest)
    target = dest / shipped[name].name if dest.is_dir() else dest
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target} exists; pass overwrite=True (--overwrite) to replace it")
    shutil.copyfile(shipped[name], target)
    return target
