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

Nothing here runs dynamics; the runner (``runner``) and the reporters write these files.  Which
folders may be written, and the lock, are ``ownership``'s; the checks of what a folder holds (the
checksums, what a resume keeps, the checked readers) are ``integrity``'s.
"""

from __future__ import annotations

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
    "CHECKSUM_FILE",
    "RUN_FILES",
    "REST_ANGLES_FILE",
    "RunFolderError",
    "FolderRepaired",
    "write_topology",
    "truncate_report",
    "dcd_layout",
    "frame_step",
    "run_first_step",
    "truncate_dcd",
    "write_status",
    "read_status",
    "not_a_run_folder",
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
