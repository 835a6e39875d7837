"""What a run folder holds, checked: the checksums of the checkpoint, the rows and frames a resume
keeps, and the readers of scene.toml, report.csv and topology.pdb that refuse a damaged file by name
(docs/reliability.md, "What a resume restores").
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import struct
import types
import typing
from pathlib import Path

import numpy as np

from ..model.scene import Scene
from .folder import CHECKSUM_FILE, RunFolderError, atomic_write, dcd_layout

__all__ = [
    "write_checksums",
    "checksum_problem",
    "dcd_problem",
    "resume_problems",
    "read_run_scene",
    "read_report",
    "read_topology",
    "dataclass_from_json",
    "json_is",
]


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


def dataclass_from_json(cls, data):
    """``cls(**data)`` for a dataclass whose fields are int, float, bool, str, list or one of them or
    None, each value of ``data`` (a JSON object, as json.loads gave it) checked first: a protocol's
    state read back from protocol.json, which no checksum guards.

    A float field takes an int too; a number must be finite (json.loads reads NaN and Infinity); a
    bool is no number.  Fields absent from ``data`` take their defaults.

    Raises
    ------
    ValueError
        Naming the field: an unknown one, a missing one without a default, or a value of another type.
    """
    if not isinstance(data, dict):
        raise ValueError(f"expected a JSON object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"unknown field {unknown[0]!r}")
    for name, value in data.items():
        hint = hints[name]
        allowed = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
        if not any(json_is(value, kind) for kind in allowed):
            want = " or ".join("null" if k is type(None) else k.__name__ for k in allowed)
            raise ValueError(f"field {name!r} is {value!r}, not {want}")
    try:
        return cls(**data)
    except TypeError as exc:  # a field without a default left out
        raise ValueError(str(exc)) from None


def json_is(value, kind) -> bool:
    """Whether a value json.loads gave is of ``kind`` (None's type, bool, int, float, str or list), as
    :func:`dataclass_from_json` reads it: a float finite and an int taken for one, a bool no number."""
    if kind is type(None):
        return value is None
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    return isinstance(value, typing.get_origin(kind) or kind)
