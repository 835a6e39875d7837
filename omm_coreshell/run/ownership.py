"""Which folders the package writes: its marker, the checks before a folder or a file is written, and
the lock that keeps a second process out (docs/reliability.md, "What is never overwritten").

- :data:`MARKER` (``.omm_coreshell``) is written into every folder the package makes to write into
  (a run, a release, a sweep, an export); :func:`check_folder` refuses a folder of other files
  without ``overwrite``, an empty path, a file, and symbolic links among the package's files;
- :func:`check_output_file` refuses an output file that would replace an input;
- :class:`FolderLock` holds ``fcntl.flock`` on the marker while a run writes the folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from .folder import CHECKSUM_FILE, RELEASE_FILE, REST_ANGLES_FILE, RUN_FILES, RunFolderError, atomic_write

__all__ = ["MARKER", "check_folder", "mark_folder", "check_output_file", "FolderLock", "is_locked"]

#: The marker file of every folder omm_coreshell makes to write into (run, release, sweep, export):
#: a folder without it that holds other files is not written unless ``overwrite`` is given.
MARKER = ".omm_coreshell"


def _owned_names() -> set[str]:
    names = {
        *RUN_FILES,
        REST_ANGLES_FILE,
        RELEASE_FILE,
        MARKER,
        "release.png",
        "relax.csv",
        "energy_steps.csv",
    }
    return names | {n + ".tmp" for n in names} | {CHECKSUM_FILE, CHECKSUM_FILE + ".tmp"}


def check_folder(
    out: str | Path, overwrite: bool = False, legacy: tuple = ("scene.toml", "status.json")
) -> Path:
    """Refuse an output folder the package must not write; return it as a Path.

    Refused: an empty path; a path that is a file or lies under one; a folder that holds files but no
    :data:`MARKER` (a folder omm_coreshell did not make), unless ``overwrite`` (a run folder of an
    older version, with scene.toml and status.json, counts as the package's); and any file the
    package writes there that is a symbolic link.

    Parameters
    ----------
    out : str or Path
        The folder.
    overwrite : bool, default False
        Write into a folder of other files anyway (only the package's own files are replaced).
    legacy : tuple of str, default ("scene.toml", "status.json")
        Files that together mark a folder of this kind written by an older version, without a marker.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    RunFolderError
        Naming the folder and the reason.
    """
    if str(out).strip() == "":
        raise RunFolderError("the output folder is empty (--out ''); name a folder")
    out = Path(out)
    for path in (out, *out.parents):
        if path.exists() or path.is_symlink():
            if not path.is_dir():
                what = "" if path == out else f" (it lies under {path})"
                raise RunFolderError(
                    f"{path}: is a file, not a folder; the folder {out} cannot be made{what}"
                )
            break
    if not out.is_dir():
        return out
    try:
        entries = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise RunFolderError(f"{out}: cannot be read ({exc.strerror})") from None
    links = [n for n in entries if n in _owned_names() and (out / n).is_symlink()]
    if links:
        raise RunFolderError(
            f"{out}: {', '.join(links)} {'is a symbolic link' if len(links) == 1 else 'are symbolic links'}; "
            "omm_coreshell writes only plain files in its folders (remove the link)"
        )
    older = bool(legacy) and all((out / name).is_file() for name in legacy)
    if entries and MARKER not in entries and not older and not overwrite:
        shown = ", ".join(entries[:3]) + (f" and {len(entries) - 3} more" if len(entries) > 3 else "")
        raise RunFolderError(
            f"{out}: holds files omm_coreshell did not write ({shown}); choose a new or empty folder, "
            "or pass --overwrite (Python: overwrite=True) to write into it anyway"
        )
    return out


def check_output_file(out: str | Path, source: str | Path) -> Path:
    """Refuse an output file that would replace an input: a file of the folder ``source``.

    Refused: an empty path, a folder, a symbolic link, and any existing file that is (or is a link
    to) a file of ``source`` that the package did not write as an output of this kind (its report,
    trajectory, scene, checkpoint...).

    Parameters
    ----------
    out : str or Path
        The file to write (a movie).
    source : str or Path
        The run folder it is made from.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    RunFolderError
        Naming the file.
    """
    if str(out).strip() == "":
        raise RunFolderError("the output file is empty (--out ''); name a file")
    out, source = Path(out), Path(source)
    if out.is_symlink():
        raise RunFolderError(f"{out}: is a symbolic link; omm_coreshell does not write through links")
    if out.is_dir():
        raise RunFolderError(f"{out}: is a folder; name the file to write")
    if out.exists() and source.is_dir():
        for name in _owned_names() | {"modes.csv", "transitions.csv", "response.png"}:
            if (source / name).exists() and os.path.samefile(out, source / name):
                raise RunFolderError(f"{out}: is {source / name}, an input; the output would replace it")
    return out


def mark_folder(out: str | Path) -> Path:
    """Make ``out`` (and its parents) and write :data:`MARKER` in it if it is not there.

    Parameters
    ----------
    out : str or Path
        The folder.

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker = out / MARKER
    if not marker.exists():
        from .. import __version__

        atomic_write(marker, f"omm_coreshell {__version__}: a folder made by omm_coreshell\n")
    return out


def is_locked(folder: str | Path) -> bool:
    """Whether a process holds the :class:`FolderLock` of ``folder`` now (False where it has no
    marker, or where fcntl is missing).

    Parameters
    ----------
    folder : str or Path
        The folder.

    Returns
    -------
    bool
        True while another process (or this one) writes it.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        return False
    try:
        fd = os.open(Path(folder) / MARKER, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # also releases a shared lock taken here
    return False


class FolderLock:
    """An exclusive lock on a folder the package writes, so that two processes cannot write it at once.

    ``with FolderLock(out):`` makes ``out`` and its :data:`MARKER` (:func:`mark_folder`) and holds
    ``fcntl.flock(LOCK_EX | LOCK_NB)`` on the marker until the block ends; the lock goes with the
    process (a kill -9 releases it).  Where fcntl is missing (Windows) there is no lock.

    Parameters
    ----------
    out : str or Path
        The folder.

    Raises
    ------
    RunFolderError
        When another process holds the lock.
    """

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self._fd = None

    def __enter__(self) -> "FolderLock":
        mark_folder(self.out)
        fd = os.open(self.out / MARKER, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            fcntl = None
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise RunFolderError(
                    f"{self.out}: another process is writing this folder (it holds the lock on "
                    f"{MARKER}); wait for it to end, or stop it first"
                ) from None
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.close(self._fd)  # releases the lock
            self._fd = None
