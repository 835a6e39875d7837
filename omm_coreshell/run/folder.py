"""The run folder on disk: what it holds, its status, and cutting it back to a checkpoint.

A run folder holds

- ``scene.toml``      the scene as resolved (every default, and [derived])
- ``system.xml``      OpenMM's XmlSerializer of the System
- ``topology.pdb``    the built shell, bonds as CONECT records
- ``report.csv``      one row per report (sampling.COLUMNS)
- ``trajectory.dcd``  one frame per trajectory interval (positions in sigma)
- ``checkpoint.chk``  the last checkpoint (OpenMM binary, platform specific)
- ``state.xml``       the same step's state, portable (run/restart.py): a resume on another
                      platform or machine continues from it
- ``status.json``     "running", "finished", "interrupted" or "failed", with the step and a message
                      (while running: the step of the last checkpoint, where a resume starts)
- ``checkpoint.rest_angles.npz``  with ``plasticity = "permanent_set"``: the set rest angles of the
                      last two checkpoints (:func:`save_rest_angles`)
- ``checkpoint.sha256``  the SHA-256 of checkpoint.chk and state.xml (:func:`write_checksums`)
- ``.omm_coreshell``  the marker: this folder was made by omm_coreshell (:func:`check_folder`); a
                      process writing the folder holds an exclusive lock on it (:class:`FolderLock`)

Nothing here runs dynamics; the runner (``runner``) and the reporters write these files.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
import time as _time
from pathlib import Path

import numpy as np
import openmm
from openmm import app, unit

from ..model.scene import Scene, dump_scene, scene_to_dict

__all__ = [
    "atomic_write",
    "MARKER",
    "CHECKSUM_FILE",
    "write_checksums",
    "checksum_problem",
    "check_folder",
    "mark_folder",
    "check_output_file",
    "FolderLock",
    "resume_problems",
    "RUN_FILES",
    "REST_ANGLES_FILE",
    "RunFolderError",
    "FolderRepaired",
    "write_topology",
    "truncate_report",
    "dcd_layout",
    "dcd_problem",
    "frame_step",
    "run_first_step",
    "truncate_dcd",
    "write_status",
    "read_status",
    "not_a_run_folder",
    "read_run_scene",
    "read_report",
    "read_topology",
    "comparable_scene",
    "write_description",
    "save_rest_angles",
    "load_rest_angles",
]

#: The checksums of the last checkpoint and its state.xml, in ``sha256sum`` format (``sha256sum -c``).
CHECKSUM_FILE = "checkpoint.sha256"
RUN_FILES = (
    "scene.toml",
    "system.xml",
    "topology.pdb",
    "report.csv",
    "trajectory.dcd",
    "checkpoint.chk",
    "state.xml",
    CHECKSUM_FILE,
    "status.json",
)
#: File beside checkpoint.chk that holds the set rest angles of a permanent_set run.
REST_ANGLES_FILE = "checkpoint.rest_angles.npz"
#: What status.json may say.
STATUSES = ("running", "finished", "interrupted", "failed")
#: File of a release folder that says where the release started (run/release.py writes it).
RELEASE_FILE = "release.toml"


def atomic_write(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` so that a kill at any moment leaves the old file or the new one whole.

    The data goes to ``path`` + ".tmp", is flushed and fsynced, then renamed over ``path``.
    The temporary file is made anew (``O_EXCL | O_NOFOLLOW``), so a symbolic link planted at its name
    is removed, never written through; the rename replaces a link at ``path`` itself, not its target.

    Parameters
    ----------
    path : str or Path
        The file to write.
    data : bytes or str
        Its whole content (str is written as UTF-8).
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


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


def write_checksums(checkpoint: str | Path, data: bytes) -> None:
    """Write :data:`CHECKSUM_FILE` beside ``checkpoint``: the SHA-256 of ``data`` (the checkpoint about
    to be written) and of the state.xml beside it (written just before), atomically.

    Written before the checkpoint itself, so a kill between the two leaves an old checkpoint that does
    not match: the resume then continues from state.xml, which does.

    Parameters
    ----------
    checkpoint : str or Path
        The checkpoint's path.
    data : bytes
        The checkpoint's content.
    """
    checkpoint = Path(checkpoint)
    lines = [f"{hashlib.sha256(data).hexdigest()}  {checkpoint.name}\n"]
    state = checkpoint.with_name("state.xml")
    if state.exists():
        lines.append(f"{hashlib.sha256(state.read_bytes()).hexdigest()}  {state.name}\n")
    atomic_write(checkpoint.with_name(CHECKSUM_FILE), "".join(lines))


def checksum_problem(path: str | Path) -> str:
    """Why the file ``path`` does not match its line of :data:`CHECKSUM_FILE` ("" if it does, or if
    there is no such line: a run of an older version).

    Parameters
    ----------
    path : str or Path
        checkpoint.chk or state.xml.

    Returns
    -------
    str
        "" or the reason.
    """
    path = Path(path)
    sums = path.with_name(CHECKSUM_FILE)
    if not sums.exists():
        return ""
    try:
        listed = dict(line.split()[::-1] for line in sums.read_text().splitlines() if line.strip())
    except (ValueError, UnicodeDecodeError):
        return f"{CHECKSUM_FILE} is damaged"
    if path.name not in listed:
        return ""
    if not path.exists():
        return f"{path.name} is missing"
    if hashlib.sha256(path.read_bytes()).hexdigest() != listed[path.name]:
        return (
            f"{path.name} does not match its checksum in {CHECKSUM_FILE}: it is damaged, or a kill cut "
            "its write short"
        )
    return ""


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


class RunFolderError(RuntimeError):
    """The output folder cannot be used as asked (holds a run, or has none to resume)."""


class FolderRepaired(UserWarning):
    """A file of a run folder was damaged or missing and was written again (the command line says
    so as a note)."""


def write_description(
    out: Path, scene: Scene, system: openmm.System, topology: app.Topology, positions: np.ndarray
) -> None:
    """Write the files that describe a run: scene.toml, system.xml and topology.pdb.

    Parameters
    ----------
    out : Path
        The run folder (it must exist).
    scene : Scene
        Written as scene.toml (:func:`~omm_coreshell.model.scene.dump_scene`).
    system : openmm.System
        Written as system.xml (XmlSerializer).
    topology : openmm.app.Topology
        Written as topology.pdb.
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma, the coordinates of topology.pdb.
    """
    atomic_write(out / "scene.toml", dump_scene(scene))
    (out / "system.xml").write_text(openmm.XmlSerializer.serialize(system))
    write_topology(out, topology, positions)


def write_topology(out: Path, topology: app.Topology, positions: np.ndarray) -> None:
    """Write topology.pdb (bonds as CONECT records), atomically.

    Parameters
    ----------
    out : Path
        The run folder.
    topology : openmm.app.Topology
        The shell's topology.
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    """
    pdb = io.StringIO()
    app.PDBFile.writeFile(topology, positions * unit.nanometer, pdb, keepIds=True)
    atomic_write(out / "topology.pdb", pdb.getvalue())


def truncate_report(path: Path, last_step: int) -> int:
    """Keep the header and the rows of report.csv with step <= last_step.

    Reading stops at a row cut short (no newline, as a kill leaves it); an empty file is deleted.  The
    file is rewritten through a temporary file.

    Parameters
    ----------
    path : Path
        report.csv.
    last_step : int
        The last step kept.

    Returns
    -------
    int
        The rows kept (0 when the file is absent or empty).
    """
    if not path.exists():
        return 0
    lines = path.read_text().splitlines(keepends=True)
    if not lines:
        path.unlink()
        return 0
    kept = [lines[0]]
    for line in lines[1:]:
        if not line.endswith("\n"):  # a row cut by the kill
            break
        try:
            step = int(line.split(",", 1)[0])
        except ValueError:  # no row (a resume checks the rows it keeps first: resume_problems)
            continue
        if step <= last_step:
            kept.append(line)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(kept))
    os.replace(tmp, path)
    return len(kept) - 1


def dcd_layout(path: Path) -> dict | None:
    """The layout of an OpenMM DCD file.

    ``first_step`` and ``interval`` are the header's and say nothing reliable about steps: OpenMM
    rewrites them (to 1 and 1, the time step scaled by the interval) once a trajectory passes 2^31
    steps.  The step of a frame is :func:`frame_step`'s.

    Parameters
    ----------
    path : Path
        The DCD file.

    Returns
    -------
    dict or None
        n_frames (whole frames on disk), first_step, interval (at least 1), header and frame (sizes in
        bytes).  None if the file is absent or shorter than a header.
    """
    if not path.exists() or path.stat().st_size < 104:
        return None
    with open(path, "rb") as fh:
        head = fh.read(104)
        first_step, interval = struct.unpack("<2i", head[12:20])
        box = struct.unpack("<i", head[48:52])[0]
        fh.seek(92)
        comments = struct.unpack("<i", fh.read(4))[0]
        fh.seek(104 + comments)
        n_atoms = struct.unpack("<i", fh.read(4))[0]
    header = 104 + comments + 8
    frame = 3 * (4 * n_atoms + 8) + (56 if box else 0)
    return {
        "n_frames": max(0, (path.stat().st_size - header) // frame),
        "first_step": first_step,
        "interval": max(interval, 1),
        "header": header,
        "frame": frame,
    }


def dcd_problem(path: Path, n_atoms: int) -> str:
    """What is wrong with the DCD file ``path`` as a trajectory of ``n_atoms`` beads ("" if nothing).

    Parameters
    ----------
    path : Path
        The DCD file.
    n_atoms : int
        The beads of the run.

    Returns
    -------
    str
        "" for an absent or empty file or a good header; else why the file is no such trajectory.
    """
    if not path.exists() or path.stat().st_size == 0:
        return ""
    with open(path, "rb") as fh:
        head = fh.read(104)
    if len(head) < 104 or struct.unpack("<i", head[:4])[0] != 84 or head[4:8] != b"CORD":
        return f"{path.name} is not a DCD file (its header is damaged or cut short)"
    layout = dcd_layout(path)
    with open(path, "rb") as fh:
        fh.seek(layout["header"] - 8)
        atoms = fh.read(4)
    if len(atoms) < 4 or struct.unpack("<i", atoms)[0] != n_atoms:
        found = "none" if len(atoms) < 4 else struct.unpack("<i", atoms)[0]
        return f"{path.name} holds frames of {found} atoms, not of this run's {n_atoms} beads"
    return ""


def resume_problems(out: Path, step: int, rows_due: list[int], frames_due: int, n_atoms: int) -> list[str]:
    """What a resume from the checkpoint at ``step`` would leave as a gap or mislabel ([] if nothing).

    A resume keeps the rows of report.csv up to ``step`` and the first ``frames_due`` frames of
    trajectory.dcd, then writes on.  Here every kept row must be there, in order and whole (the
    steps ``rows_due``), and trajectory.dcd must be a DCD file of ``n_atoms`` beads with at least
    ``frames_due`` frames; rows and frames after ``step`` are not looked at (the resume writes them
    again).

    Parameters
    ----------
    out : Path
        The run folder.
    step : int
        The checkpoint's step.
    rows_due : list of int
        The steps of the rows up to ``step``.
    frames_due : int
        The frames up to ``step``.
    n_atoms : int
        The beads of the run.

    Returns
    -------
    list of str
        One sentence per problem, naming the file and what it lacks.
    """
    problems = []
    report = out / "report.csv"
    if rows_due and not report.exists():
        problems.append(f"report.csv is missing (the {len(rows_due)} rows up to step {step} are lost)")
    elif report.exists():
        try:
            lines = report.read_bytes().decode("utf-8").splitlines(keepends=True)
        except UnicodeDecodeError as exc:
            lines, bad = [], f"report.csv is not text ({exc.reason} at byte {exc.start})"
            problems.append(bad)
        if lines or rows_due:
            header = lines[0].rstrip("\n").split(",") if lines else []
            if not header or header[0] != "step":
                problems.append("report.csv has no header (its first line is not the column names)")
            got, line_no = [], 1
            for line_no, line in enumerate(lines[1:], start=2):
                if not line.endswith("\n"):
                    break  # a row cut by a kill, the last one
                fields = line.rstrip("\n").split(",")
                try:
                    row_step = int(fields[0])
                except ValueError:
                    problems.append(f"report.csv line {line_no} is no row ({line[:40].rstrip()!r})")
                    continue
                if row_step <= step:
                    if len(fields) != len(header):
                        problems.append(
                            f"report.csv line {line_no} (step {row_step}) has {len(fields)} fields, "
                            f"not the header's {len(header)}"
                        )
                    got.append(row_step)
            if got != rows_due:
                missing = sorted(set(rows_due) - set(got))
                if missing:
                    shown = ", ".join(map(str, missing[:5])) + (", ..." if len(missing) > 5 else "")
                    problems.append(
                        f"report.csv lacks {len(missing)} of the {len(rows_due)} rows up to step {step} "
                        f"(steps {shown})"
                    )
                else:
                    problems.append(f"report.csv's rows up to step {step} are out of order or repeated")
    dcd = out / "trajectory.dcd"
    bad = dcd_problem(dcd, n_atoms)
    if bad:
        problems.append(bad)
    elif frames_due:
        layout = dcd_layout(dcd)
        have = 0 if layout is None else layout["n_frames"]
        if have < frames_due:
            problems.append(
                f"trajectory.dcd holds {have} frames; the checkpoint at step {step} follows {frames_due} "
                f"(frames {have + 1} to {frames_due} are lost)"
            )
    return problems


def frame_step(k: int, interval: int, first_step: int = 0) -> int:
    """The step of frame ``k`` (0-based) of a run's trajectory.dcd, from the run itself.

    OpenMM's DCDReporter writes a frame at each multiple of ``interval`` (run.trajectory_interval) after
    the run's ``first_step`` (0 for a compression run; the release step for a release), so frame k is
    at (first_step // interval + 1 + k) * interval.  Never from the DCD header (:func:`dcd_layout`).

    Parameters
    ----------
    k : int
        Frame index, 0-based.
    interval : int
        The trajectory interval, in steps.
    first_step : int, default 0
        The step the run started from (:func:`run_first_step`).

    Returns
    -------
    int
        The step of frame k.
    """
    interval = int(interval)
    return (int(first_step) // interval + 1 + int(k)) * interval


def run_first_step(out: str | Path) -> int:
    """The step the run in folder ``out`` started from: a release's step (release.toml), else 0.

    Parameters
    ----------
    out : str or Path
        The run folder.

    Returns
    -------
    int
        ``release.step`` of release.toml, or 0 when the folder has none.
    """
    path = Path(out) / RELEASE_FILE
    if not path.exists():
        return 0
    from ..model.scene import parse_toml

    return int(parse_toml(path.read_text())["release"]["step"])


def _int32(value: int) -> int:
    """``value`` wrapped into a signed 32-bit integer (a DCD header field)."""
    return (int(value) + 2**31) % 2**32 - 2**31


def truncate_dcd(path: Path, n_frames: int) -> int:
    """Cut an OpenMM DCD file to its first n_frames frames, fixing the header.

    The header's frame count and last step are rewritten; a file shorter than a header is emptied.

    Parameters
    ----------
    path : Path
        The DCD file.
    n_frames : int
        Frames to keep.

    Returns
    -------
    int
        The frames kept (fewer if the file holds fewer).
    """
    layout = dcd_layout(path)
    if layout is None:
        if path.exists():
            path.write_bytes(b"")
        return 0
    keep = min(layout["n_frames"], n_frames)
    with open(path, "r+b") as fh:
        fh.truncate(layout["header"] + keep * layout["frame"])
        fh.seek(8)
        fh.write(struct.pack("<i", keep))
        fh.seek(20)
        # the header's last step, in the header's own terms (see dcd_layout); wrapped as a writer past
        # 2^31 steps wraps it
        fh.write(struct.pack("<i", _int32(layout["first_step"] + max(keep - 1, 0) * layout["interval"])))
    return keep


def write_status(out: Path, status: str, step: int, message: str = "", resumed: dict | None = None) -> None:
    """Write status.json: the status, the step, a message and the time.

    ``resumes``, the list of resumes that continued from state.xml (another platform or machine: step,
    from, to, reason), is carried over from the status.json already there; ``resumed`` adds one.  The
    file is written through a temporary file; the time is local.

    Parameters
    ----------
    out : Path
        The run folder.
    status : str
        "running", "finished", "interrupted" or "failed".
    step : int
        The step (while running: the step of the last checkpoint, where a resume starts).
    message : str, default ""
        A message (e.g. the error of a failed run).
    resumed : dict, optional
        One more resume from state.xml (step, from, to, reason) for ``resumes``.
    """
    out = Path(out)
    try:
        resumes = list(read_status(out).get("resumes", []))
    except RunFolderError:  # a damaged status.json: its list of resumes is lost, the rest is rewritten
        resumes = []
    if resumed is not None:
        resumes.append(resumed)
    data = {"status": status, "step": step, "message": message, "time": _time.strftime("%Y-%m-%dT%H:%M:%S")}
    if resumes:
        data["resumes"] = resumes
    atomic_write(out / "status.json", json.dumps(data, indent=1))


def read_run_scene(out: str | Path) -> Scene:
    """The scene of the run folder ``out`` (its scene.toml), checked to be one a run wrote.

    A run writes scene.toml with a ``[derived]`` table (bead counts, the built length, the steps),
    which :func:`~omm_coreshell.model.scene.load_scene` checks against the parameters; a scene.toml
    without it was cut short or written by hand, and would give the run other parameters silently.

    Parameters
    ----------
    out : str or Path
        The run folder.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    RunFolderError
        If scene.toml is absent or has no [derived] table.
    SceneError
        If it is not a valid scene (the message names the file).
    """
    from ..model.scene import load_scene, read_toml

    path = Path(out) / "scene.toml"
    if not path.exists():
        raise RunFolderError(f"{out}: is not a run folder (it has no scene.toml)")
    if "derived" not in read_toml(path):
        raise RunFolderError(
            f"{path}: has no [derived] table, which every run writes at its end: the file was cut short "
            "or edited, and its parameters cannot be trusted to be the run's"
        )
    return load_scene(path)


def read_report(out: str | Path):
    """The run folder's report.csv as a DataFrame, checked: text, a header with ``step``, numbers,
    and steps that increase.

    A row cut short by a kill (the last line, without its newline) is left out, as a resume does.

    Parameters
    ----------
    out : str or Path
        The run folder.

    Returns
    -------
    pandas.DataFrame
        The rows.

    Raises
    ------
    RunFolderError
        Naming report.csv and what is wrong with it.
    """
    import pandas as pd

    path = Path(out) / "report.csv"
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise RunFolderError(f"{out}: is not a run folder (it has no report.csv)") from None
    except UnicodeDecodeError as exc:
        raise RunFolderError(
            f"{path}: is not text ({exc.reason} at byte {exc.start}): it is damaged"
        ) from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # a row cut by a kill
    if not text.startswith("step,"):
        raise RunFolderError(f"{path}: has no header (its first line is not the column names): it is damaged")
    try:
        df = pd.read_csv(io.StringIO(text))
    except (ValueError, pd.errors.ParserError) as exc:
        raise RunFolderError(f"{path}: is not a table ({str(exc).splitlines()[0]}): it is damaged") from None
    bad = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    if bad:
        raise RunFolderError(f"{path}: column {bad[0]} holds values that are not numbers: it is damaged")
    steps = df["step"].to_numpy()
    if len(steps) > 1 and not (steps[1:] > steps[:-1]).all():
        k = int(np.flatnonzero(steps[1:] <= steps[:-1])[0]) + 1
        raise RunFolderError(
            f"{path}: its steps do not increase (row {k + 1}: step {steps[k]} after {steps[k - 1]}): "
            "it is damaged"
        )
    return df


def read_topology(out: str | Path):
    """The run folder's topology.pdb as an mdtraj Topology, checked against scene.toml's bead count.

    Parameters
    ----------
    out : str or Path
        The run folder.

    Returns
    -------
    mdtraj.Topology
        The topology.

    Raises
    ------
    RunFolderError
        Naming topology.pdb, if it cannot be read or holds another number of beads than the scene.
    """
    import mdtraj as md

    path = Path(out) / "topology.pdb"
    if not path.exists():
        raise RunFolderError(f"{out}: is not a run folder (it has no topology.pdb)")
    n_beads = read_run_scene(out).shell.n_beads
    try:
        top = md.load_topology(str(path))
    except Exception as exc:  # noqa: BLE001 - mdtraj's PDB reader fails in many ways on a damaged file
        raise RunFolderError(f"{path}: cannot be read as a PDB file ({type(exc).__name__}: {exc})") from None
    if top.n_atoms != n_beads:
        raise RunFolderError(
            f"{path}: holds {top.n_atoms} atoms, not the scene's {n_beads} beads: it is damaged (a resume "
            "writes it again)"
        )
    return top


def not_a_run_folder(
    out: str | Path, needs=("scene.toml", "report.csv", "topology.pdb", "trajectory.dcd")
) -> str:
    """Why ``out`` cannot be read as a run folder ("" if it can): the files it lacks.

    Parameters
    ----------
    out : str or Path
        The folder.
    needs : sequence of str, default ("scene.toml", "report.csv", "topology.pdb", "trajectory.dcd")
        The files a run folder must hold.

    Returns
    -------
    str
        "<out> is not a run folder (missing ...)", or "" if it has every file.
    """
    missing = [f for f in needs if not (Path(out) / f).exists()]
    return f"{out} is not a run folder (missing {', '.join(missing)})" if missing else ""


def read_status(out: str | Path) -> dict:
    """The run folder's status.json, or {"status": "absent"}.

    Parameters
    ----------
    out : str or Path
        The run folder.

    Returns
    -------
    dict
        status.json's content (status, step, message, time, and resumes if any), or {"status":
        "absent", "step": 0, "message": ""} when there is none.

    Raises
    ------
    RunFolderError
        If status.json is there but is no status file (not JSON, no status, or unreadable).
    """
    path = Path(out) / "status.json"
    if not path.exists():
        return {"status": "absent", "step": 0, "message": ""}
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise RunFolderError(
            f"{path}: is not a readable status file ({exc}); the folder is damaged"
        ) from None
    if not isinstance(data, dict) or data.get("status") not in STATUSES:
        raise RunFolderError(
            f"{path}: is not a status file (expected a JSON object whose status is one of "
            f"{', '.join(STATUSES)}); the folder is damaged"
        )
    return data


def comparable_scene(scene: Scene) -> dict:
    """The scene as a dict, less what may change between a run and its resume (run.steps).

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    dict
        :func:`~omm_coreshell.model.scene.scene_to_dict` of the scene without ``run.steps``.
    """
    d = scene_to_dict(scene)
    d.get("run", {}).pop("steps", None)
    return d


def save_rest_angles(path: str | Path, step: int, theta0: np.ndarray) -> None:
    """Write (step, theta0) as the current pair of ``path``, keeping the current one as previous.

    The file is an npz with ``steps`` shape=(2,) and ``theta0`` shape=(2, n_angles), radians;
    it is written to a temporary file, then renamed.  A new (or unreadable) file holds the pair twice.

    Parameters
    ----------
    path : str or Path
        The npz file (:data:`REST_ANGLES_FILE` beside checkpoint.chk).
    step : int
        The checkpoint's step.
    theta0 : ndarray, shape (n_angles,)
        The rest angles at that step, in radians.
    """
    path = Path(path)
    steps = [int(step), int(step)]
    arrays = [np.asarray(theta0, dtype=float)] * 2
    if path.exists():
        try:
            with np.load(path) as old:
                steps[1], arrays[1] = int(old["steps"][0]), old["theta0"][0]
        except (OSError, ValueError, KeyError):
            pass
    buffer = io.BytesIO()
    np.savez(buffer, steps=np.array(steps), theta0=np.stack(arrays))
    atomic_write(path, buffer.getvalue())


def load_rest_angles(path: str | Path, step: int) -> np.ndarray:
    """The rest angles stored in ``path`` for ``step``.

    Parameters
    ----------
    path : str or Path
        The npz file written by :func:`save_rest_angles`.
    step : int
        The checkpoint's step.

    Returns
    -------
    ndarray, shape (n_angles,)
        The rest angles, in radians.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        Naming the steps it holds, if it has none for that step.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"{path}: no stored rest angles; a permanent_set run keeps its set "
            "rest angles there beside checkpoint.chk"
        )
    with np.load(path) as data:
        steps = [int(s) for s in data["steps"]]
        for k, s in enumerate(steps):
            if s == int(step):
                return np.array(data["theta0"][k])
    raise ValueError(
        f"{path}: holds rest angles for steps {sorted(set(steps))}, none for the checkpoint's step {step}"
    )
