"""Hostile input, as tables: every scene key and every subcommand's options given values that cannot
be meant, and every file of a run folder damaged, each run through the command line in-process
(``run_cli``) and judged by its exit status, its stderr and what it left on disk.

``tests/test_hostile.py`` asserts on these tables (a quick tier and an exhaustive one, marked slow);
``scripts/hostile_sweep.py`` prints the counts (tried, refused cleanly, recovered, tracebacks, data
lost).  A case's outcome (:func:`judge`) is one of

- ``refused``: exit status 2 with a one-line message on stderr (the bad file, key or option named);
- ``ok``: exit status 0 and what it wrote is right (a finished run, its rows and frames complete);
- ``recovered``: exit status 0 after damage, with a note on stderr saying what was done;
- ``failed-run``: exit status 3 (a blow-up, reported as one);
- ``stopped``: exit status 75, a time limit reached and checkpointed (``--max-hours 1e-300``);
- ``traceback``: a Python traceback, an internal error (70) or any other status;
- ``lost``: exit status 0 but rows or frames missing, misplaced or not finite.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import random
import shutil
from pathlib import Path

import numpy as np

from omm_coreshell.cli.main import run_cli
from omm_coreshell.model.scene import SECTIONS

#: The scene every scene-key case starts from: 152 beads, 20 steps on Reference (about 0.3 s a run).
TINY = {
    "shell": {"R0": 3.0, "L0": 6.0},
    "core": {"R_in": 2.0},
    "walls": {"v": -0.05, "target": 0.97},
    "dynamics": {},
    "run": {
        "platform": "Reference",
        "steps": 20,
        "report_interval": 10,
        "trajectory_interval": 10,
        "checkpoint_interval": 10,
    },
}
#: The base run of the damage cases: 200 steps, rows every 20, frames every 40, checkpoints every 60.
BASE_RUN = {
    **TINY,
    "run": {
        **TINY["run"],
        "steps": 200,
        "report_interval": 20,
        "trajectory_interval": 40,
        "checkpoint_interval": 60,
    },
}

#: Values that cannot be meant, for a key or an option (the quick tier's first).
QUICK_VALUES = {"nan": math.nan, "inf": math.inf, "zero": 0, "negative": -1, "huge": 1e30, "text": "x"}
MORE_VALUES = {
    "-inf": -math.inf,
    "tiny": 1e-300,
    "huge-int": 2**63,
    "half": 0.5,
    "bool": True,
    "list": [1],
    "table": {"a": 1},
    "empty": "",
}


def toml(value) -> str:
    """``value`` as a TOML value (nan, inf, strings, lists and inline tables included)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(map(toml, value)) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def scene_text(tables: dict) -> str:
    """A scene file of ``tables``."""
    return "".join(
        f"[{name}]\n" + "".join(f"{k} = {toml(v)}\n" for k, v in table.items())
        for name, table in tables.items()
    )


def scene_keys() -> list[str]:
    """Every key of a scene (release.* included), dotted."""
    return [f"{name}.{f.name}" for name, cls in SECTIONS.items() for f in dataclasses.fields(cls)]


@dataclasses.dataclass
class Result:
    """What one case did: its exit status, stdout, stderr and the outcome :func:`judge` gave."""

    case: str
    status: int
    out: str
    err: str
    outcome: str = ""
    why: str = ""


def call(argv: list[str]) -> tuple[int, str, str]:
    """Run the command line in-process; return (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = run_cli([str(a) for a in argv])
        except SystemExit as exc:  # pragma: no cover - run_cli returns, never exits
            status = exc.code if isinstance(exc.code, int) else 1
    return status, out.getvalue(), err.getvalue()


def run_folder_problem(folder: Path, steps: int, report_interval: int, trajectory_interval: int) -> str:
    """Why the run folder is not a complete, finite run of ``steps`` ("" if it is)."""
    import pandas as pd

    from omm_coreshell.run.folder import dcd_layout, read_status

    try:
        status = read_status(folder)
    except Exception as exc:  # noqa: BLE001 - any failure to read is a problem
        return f"status.json: {exc}"
    if status["status"] != "finished":
        return f"status {status['status']!r} after exit 0"
    report = pd.read_csv(folder / "report.csv")
    want = list(range(report_interval, steps + 1, report_interval))
    if list(report["step"]) != want:
        return f"report.csv steps {list(report['step'])[:5]}... are not {want[:5]}... ({len(want)} rows)"
    numeric = report.select_dtypes("number").drop(columns=["L", "L_over_L0"], errors="ignore")
    if not np.isfinite(numeric.to_numpy()).all():
        return "report.csv holds values that are not finite"
    layout = dcd_layout(folder / "trajectory.dcd")
    frames = 0 if layout is None else layout["n_frames"]
    if frames != steps // trajectory_interval:
        return f"trajectory.dcd holds {frames} frames, not {steps // trajectory_interval}"
    if frames:  # a shell that flew apart is no finished run, however finite its numbers
        from mdtraj.formats import DCDTrajectoryFile

        from omm_coreshell.model.scene import load_scene

        shell = load_scene(folder / "scene.toml").shell
        with DCDTrajectoryFile(str(folder / "trajectory.dcd")) as fh:
            xyz = fh.read()[0]
        size = 10 * (shell.R0 + shell.L0) + 10
        if not np.isfinite(xyz).all() or np.abs(xyz).max() > size:
            return f"the shell left a box of {size:g} sigma (|x| up to {np.abs(xyz).max():.3g}): it blew up"
    return ""


def judge(result: Result, check=None) -> Result:
    """Give ``result`` its outcome (see the module docstring); ``check()`` -> "" or what is wrong,
    for exit status 0."""
    s, err = result.status, result.err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    if "Traceback" not in err and s == 75:  # a time limit reached, checkpointed (--max-hours tiny)
        result.outcome, result.why = "stopped", lines[0] if lines else ""
    elif "Traceback" in err or s not in (0, 2, 3):
        result.outcome, result.why = "traceback", (lines[-1] if lines else f"exit {s}")
    elif s == 2:
        named = bool(lines) and len(lines) <= 12
        result.outcome = "refused" if named else "traceback"
        result.why = lines[-1] if lines else "exit 2 without a message"
    elif s == 3:
        result.outcome, result.why = "failed-run", lines[0] if lines else ""
    else:
        wrong = check() if check is not None else ""
        if wrong:
            result.outcome, result.why = "lost", wrong
        elif "note:" in err or "repaired" in err:
            result.outcome, result.why = "recovered", lines[0] if lines else ""
        else:
            result.outcome = "ok"
    return result


# Scene keys ------------------------------------------------------------------------------------
def scene_key_case(tmp: Path, key: str, value) -> Result:
    """Run the tiny scene with ``key`` set to ``value``."""
    section, name = key.split(".")
    tables = {k: dict(v) for k, v in TINY.items()}
    if section == "release":
        tables["release"] = {"time": 0.01}
    tables.setdefault(section, {})[name] = value
    path = tmp / "scene.toml"
    path.write_text(scene_text(tables))
    out = tmp / "out"
    r = TINY["run"]
    result = Result(f"scene {key} = {toml(value)}", *call(["run", path, "--out", out, "--quiet"]))
    return judge(
        result,
        lambda: (
            run_folder_problem(out, r["steps"], r["report_interval"], r["trajectory_interval"])
            if key not in ("run.steps", "run.report_interval", "run.trajectory_interval")
            else ""
        ),
    )


# Garbage files where a file is read ------------------------------------------------------------
GARBAGE = {
    "binary": b"\xff\xfe\x00\x01binary\x00",
    "latin-1": "[shell]\nR0 = 3.0  # caf\xe9\n".encode("latin-1"),
    "empty": b"",
    "not-toml": b"[shell\nR0 = = 3\n",
    "wrong-type": b'[shell]\nR0 = "three"\nL0 = 6.0\n',
    "array-table": b"[[shell]]\nR0 = 3.0\n",
    "no-shell": b"[run]\nsteps = 10\n",
}


def garbage_file_cases(tmp: Path, base: Path) -> list[tuple[str, list]]:
    """(id, argv) for every subcommand that reads a file, given each garbage file, a folder and a
    missing path in its place."""
    files = {}
    for name, data in GARBAGE.items():
        p = tmp / f"{name}.toml"
        p.write_bytes(data)
        files[name] = p
    files["a-folder"] = tmp
    files["missing"] = tmp / "missing.toml"
    out = tmp / "o"
    cases = []
    for name, p in files.items():
        cases += [
            (f"run {name}", ["run", p, "--out", out, "--quiet"]),
            (f"info {name}", ["info", p, "--timed-steps", 1, "--warmup", 0]),
            (f"sweep {name}", ["sweep", p, "--out", out, "--dry-run"]),
            (f"release {name}", ["release", p, "--out", out, "--quiet"]),
            (f"analyze {name}", ["analyze", p, "--quiet", "--no-pictures"]),
            (f"export {name}", ["export", p, "--format", "xyz"]),
            (f"movie {name}", ["movie", p, "--quiet"]),
            (f"collect {name}", ["collect", p, "--no-modes"]),
        ]
    return cases


# Options ---------------------------------------------------------------------------------------
def option_cases(tmp: Path, scene: Path, run: Path, values=QUICK_VALUES) -> list[tuple[str, list]]:
    """(id, argv) for each numeric option of each subcommand, given each of ``values``, and the
    output paths that cannot be meant."""
    o = tmp / "o"
    table = {
        "run": (["run", scene, "--out", o, "--quiet"], ["--steps", "--max-hours"]),
        "info": (["info", scene], ["--steps", "--timed-steps", "--warmup"]),
        "sweep": (["sweep", scene, "--out", o, "--quiet"], ["--workers", "--threads-per-run", "--max-hours"]),
        "release": (
            ["release", run, "--out", o, "--quiet", "--no-analysis", "--at", "0.99", "--time", "0.01"],
            ["--at", "--time", "--report-interval", "--trajectory-interval"],
        ),
        "analyze": (["analyze", run, "--quiet", "--no-pictures"], ["--every", "--at"]),
        "export": (["export", run, "--format", "xyz", "--out", o], ["--every"]),
        "movie": (["movie", run, "--quiet", "--out", tmp / "m.gif"], ["--every", "--fps", "--dpi"]),
        "collect": (["collect", tmp, "--no-modes"], ["--workers"]),
        "reproduce": (["reproduce", "list"], ["--factor"]),
    }
    cases = []
    for command, (argv, options) in table.items():
        for option in options:
            for name, value in values.items():
                text = toml(value).strip('"') if not isinstance(value, (list, dict)) else str(value)
                cases.append((f"{command} {option} {name}", [*argv, option, text]))
    cases += [
        ("run --out ''", ["run", scene, "--out", "", "--quiet"]),
        ("run --out a file", ["run", scene, "--out", scene, "--quiet"]),
        ("run --out under a file", ["run", scene, "--out", scene / "sub", "--quiet"]),
        ("run --steps 1e13", ["run", scene, "--out", o, "--quiet", "--steps", str(10**13)]),
        ("run --steps past L = 0", ["run", scene, "--out", o, "--quiet", "--steps", str(10**6)]),
        (
            "release --out SRC --overwrite",
            [
                "release",
                run,
                "--out",
                run,
                "--overwrite",
                "--at",
                "0.99",
                "--time",
                "0.01",
                "--quiet",
                "--no-analysis",
            ],
        ),
        ("movie --out SRC/report.csv", ["movie", run, "--out", run / "report.csv", "--quiet"]),
        ("movie --out SRC", ["movie", run, "--out", run, "--quiet"]),
        ("export --out ''", ["export", run, "--format", "xyz", "--out", ""]),
        ("sweep --out ''", ["sweep", scene, "--out", "", "--quiet"]),
        ("run --resume no folder", ["run", "--out", tmp / "nothing", "--resume", "--quiet"]),
        ("run --platform Metal", ["run", scene, "--out", o, "--quiet", "--platform", "Metal"]),
    ]
    return cases


# Damaged run folders ---------------------------------------------------------------------------
DAMAGED_FILES = (
    "report.csv",
    "trajectory.dcd",
    "checkpoint.chk",
    "state.xml",
    "status.json",
    "scene.toml",
    "topology.pdb",
)
DAMAGES = ("truncated", "zeroed", "shuffled", "garbage", "deleted")


def damage(path: Path, how: str, seed: int = 0) -> None:
    """Damage the file ``path``: cut it to half, zero it, shuffle its lines (a binary file: its
    halves swapped), overwrite it with random bytes of its size, or delete it."""
    rng = random.Random(seed)
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "zeroed":
        path.write_bytes(bytes(len(data)))
    elif how == "shuffled":
        if path.suffix in (".csv", ".json", ".toml", ".xml", ".pdb"):
            lines = data.split(b"\n")
            head, rest = lines[:1], lines[1:]
            rng.shuffle(rest)
            path.write_bytes(b"\n".join(head + rest))
        else:
            path.write_bytes(data[len(data) // 2 :] + data[: len(data) // 2])
    elif how == "garbage":
        path.write_bytes(bytes(rng.randrange(256) for _ in range(len(data))))
    elif how == "deleted":
        path.unlink()
    else:
        raise ValueError(how)


def make_base_run(folder: Path) -> Path:
    """The finished 200-step run the damage cases copy."""
    scene = folder.parent / "base.toml"
    scene.write_text(scene_text(BASE_RUN))
    status, _, err = call(["run", scene, "--out", folder, "--quiet"])
    assert status == 0, err
    return folder


DAMAGE_COMMANDS = {
    "resume": lambda d, tmp: ["run", "--out", d, "--resume", "--quiet", "--steps", "260"],
    "analyze": lambda d, tmp: ["analyze", d, "--quiet", "--no-pictures"],
    "export": lambda d, tmp: ["export", d, "--format", "xyz", "--out", tmp / "x"],
    "release": lambda d, tmp: [
        "release",
        d,
        "--at",
        "0.9995",
        "--time",
        "0.01",
        "--out",
        tmp / "rel",
        "--quiet",
        "--no-analysis",
    ],
    "movie": lambda d, tmp: ["movie", d, "--quiet", "--no-modes", "--out", tmp / "m.gif", "--dpi", "20"],
}


def damage_case(tmp: Path, base: Path, name: str, how: str, command: str) -> Result:
    """Copy the base run, damage its file ``name`` as ``how``, run ``command`` on it."""
    d = tmp / "run"
    shutil.copytree(base, d)
    damage(d / name, how)
    result = Result(f"{command} after {name} {how}", *call(DAMAGE_COMMANDS[command](d, tmp)))
    r = BASE_RUN["run"]
    check = (
        (lambda: run_folder_problem(d, 260, r["report_interval"], r["trajectory_interval"]))
        if command == "resume"
        else None
    )
    return judge(result, check)


def fresh(tmp: Path, name: str) -> Path:
    """An empty folder ``tmp/name`` (removed first if there)."""
    p = tmp / name
    if p.exists():
        shutil.rmtree(p)
    p.mkdir(parents=True)
    return p


def counts(results: list[Result]) -> dict:
    """Outcome -> number of cases."""
    out = {"tried": len(results)}
    for key in ("refused", "ok", "recovered", "failed-run", "stopped", "traceback", "lost"):
        out[key] = sum(r.outcome == key for r in results)
    return out
