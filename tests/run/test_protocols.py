"""The quasistatic and adaptive protocols as runs: the run folder, the rows, the refusals and the resume
after a kill."""

import json
import math
import re
import signal
import subprocess
import sys
import time

import mdtraj as md
import numpy as np
import pandas as pd
import pytest

from omm_coreshell import Run, RunFolderError, SceneError, build_system, dump_scene, scene_from_dict
from omm_coreshell.run.protocols import AdaptiveRun, QuasistaticRun
from omm_coreshell.run.sampling import COLUMNS

QS = {
    "shell": {"R0": 4.0, "L0": 8.0, "t": 0.46, "excluded_volume": False},
    "walls": {"v": -0.05, "target": 0.985, "protocol": "quasistatic", "increment": 0.002},
    "dynamics": {"temperature": 0.0},
    "run": {"platform": "Reference", "report_interval": 100, "trajectory_interval": 300},
}
QS_EXTRA = "increment evaluations tries residual_force imbalance converged released event".split()


def _tables(base, **changes):
    d = json.loads(json.dumps(base))
    for key, value in changes.items():
        table, name = key.split(".")
        d[table][name] = value
    return d


def test_quasistatic_run_folder(tmp_path):
    """One row per increment after the relaxed start, numbered as a steady run numbers its rows; L is the
    wall's, time (L - L0)/v; every row converged, its largest force below the tolerance and its walls
    in balance; a frame every trajectory_interval / report_interval increments."""
    scene = scene_from_dict(QS)
    run = Run(scene, tmp_path / "q", progress=False)
    assert isinstance(run, QuasistaticRun)
    run.run()
    rep = pd.read_csv(tmp_path / "q" / "report.csv")
    assert list(rep.columns) == [c[0] for c in COLUMNS] + QS_EXTRA
    assert list(rep.step) == [100 * k for k in range(len(rep))]
    L0 = build_system(scene).lattice.length
    assert rep.L.iloc[0] == pytest.approx(L0) and rep.L_over_L0.iloc[-1] <= 0.985 < rep.L_over_L0.iloc[-2]
    assert np.allclose(rep.time, (rep.L - L0) / scene.walls.v)
    assert np.allclose(np.diff(rep.L.values), -rep.increment.values[1:] * L0)
    n = scene.shell.n_beads
    assert rep.converged.all() and (rep.residual_force <= 1e-2).all()
    assert (rep.imbalance <= 1e-2 * math.sqrt(n)).all()
    assert np.allclose(rep.F_wall - rep.F_wall_fixed, 0, atol=1e-2 * math.sqrt(n))
    assert (rep.E_kinetic == 0).all() and rep.event.sum() == 0 and rep.F_wall.iloc[-1] > 100
    traj = md.load(tmp_path / "q" / "trajectory.dcd", top=tmp_path / "q" / "topology.pdb")
    framed = rep[(rep.step % 300 == 0) & (rep.step > 0)]
    assert traj.n_frames == len(framed) > 0
    lo, hi = build_system(scene).lattice.end_rings
    L_frames = traj.xyz[:, hi, 2].mean(axis=1) - traj.xyz[:, lo, 2].mean(axis=1)
    assert np.allclose(L_frames, framed.L_shell, atol=1e-5)
    assert json.loads((tmp_path / "q" / "status.json").read_text())["status"] == "finished"


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"walls.force_tolerance": 0.1, "walls.protocol": "steady"}, "walls.force_tolerance"),
        ({"walls.protocol": "quasi"}, "walls.protocol"),
        ({"walls.force_tolerance": -1.0}, "walls.force_tolerance"),
        ({"walls.force_tolerance": 1e-12}, "walls.force_tolerance"),  # below the forces' rounding
        ({"walls.min_increment": 0.01}, "walls.min_increment"),
        ({"walls.increment": 1.5}, "walls.increment"),
        ({"walls.thermal_steps": 10}, "walls.thermal_steps"),
        ({"walls.imperfection": "thermal", "walls.imperfection_size": 0.1}, "walls.imperfection_size"),
        ({"walls.imperfection": "shake"}, "walls.imperfection"),
        ({"walls.stability_check": 1}, "walls.stability_check"),  # true or false, not a number
        ({"walls.stability_check": True, "run.platform": "OpenCL"}, "walls.stability_check"),  # single
        ({"walls.v": 0.0, "run.steps": 10}, "walls.v"),
        ({"walls.protocol": "adaptive"}, "walls.increment"),  # a quasistatic key in an adaptive scene
    ],
)
def test_bad_protocol_settings_are_refused_with_the_key_named(changes, key):
    tables = _tables(QS, **changes)
    with pytest.raises(SceneError, match=key.replace(".", r"\.")):
        scene_from_dict(tables)


def test_adaptive_needs_rows_on_wall_updates():
    tables = _tables(QS, **{"walls.protocol": "adaptive", "run.report_interval": 105})
    del tables["walls"]["increment"]
    with pytest.raises(SceneError, match=r"run\.report_interval"):
        scene_from_dict(tables)


def _cli_kill_and_resume(tmp_path, scene, rows_before_kill):
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(scene))
    cli = [sys.executable, "-m", "omm_coreshell.cli.main", "run", str(path), "--quiet"]
    subprocess.run(cli + ["--out", str(tmp_path / "straight")], check=True, capture_output=True)
    proc = subprocess.Popen(cli + ["--out", str(tmp_path / "killed")], stdout=subprocess.DEVNULL)
    report = tmp_path / "killed" / "report.csv"
    deadline = time.time() + 300
    while proc.poll() is None and time.time() < deadline:
        if report.exists() and len(report.read_text().splitlines()) > rows_before_kill:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before the kill"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    rows_at_kill = len(report.read_text().splitlines()) - 1
    killed_status = json.loads((tmp_path / "killed" / "status.json").read_text())
    done = subprocess.run(
        cli[:4] + ["--out", str(tmp_path / "killed"), "--resume", "--quiet"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return rows_at_kill, killed_status


def test_quasistatic_resumes_exactly_after_kill_9(tmp_path):
    """A quasistatic run killed with SIGKILL mid-run and resumed writes the straight run's report.csv
    byte for byte, and its frames exactly (random imperfections: the draws depend on the seed and
    the increment's number only). The killed run's status.json names the step of its last checkpoint
    and that row's L/L0 (a protocol's run has no total of steps to count against)."""
    scene = scene_from_dict(_tables(QS, **{"walls.target": 0.98}))
    rows_at_kill, status = _cli_kill_and_resume(tmp_path, scene, 4)
    a, b = tmp_path / "straight", tmp_path / "killed"
    straight = pd.read_csv(a / "report.csv")
    assert 4 <= rows_at_kill < len(straight)
    assert status["status"] == "running" and status["step"] > 0
    x = straight.set_index("step").L_over_L0[status["step"]]
    assert status["message"] == f"last checkpoint at step {status['step']}, L/L0 = {x:.5f} (target 0.98)"
    assert (a / "report.csv").read_bytes() == (b / "report.csv").read_bytes()
    ta = md.load(a / "trajectory.dcd", top=a / "topology.pdb")
    tb = md.load(b / "trajectory.dcd", top=b / "topology.pdb")  # (the headers differ: a creation time)
    assert ta.n_frames == tb.n_frames > 0 and np.array_equal(ta.xyz, tb.xyz)


# A run that dies inside a checkpoint's writes: the n-th checkpoint's companions (state.xml, protocol.json)
# are on disk, and the checksums too or not, but not the checkpoint itself.
_DIE_IN_CHECKPOINT = """
import os, sys
from omm_coreshell.run import reporters
window, n = sys.argv[1], int(sys.argv[2])
calls = {"n": 0}
write_checksums, atomic_write = reporters.write_checksums, reporters.atomic_write

def checksums(path, data):
    calls["n"] += 1
    if window == "before-checksums" and calls["n"] == n:
        os._exit(9)
    write_checksums(path, data)

def write(path, data):
    if window == "before-checkpoint" and calls["n"] == n:
        os._exit(9)
    atomic_write(path, data)

reporters.write_checksums, reporters.atomic_write = checksums, write
from omm_coreshell.cli.main import entry_point
sys.argv = ["omm-coreshell"] + sys.argv[3:]
entry_point()
"""


@pytest.fixture(scope="module")
def checked_straight(tmp_path_factory):
    """A quasistatic run with the stability test (protocol.json holds arrays too), run straight."""
    root = tmp_path_factory.mktemp("checked")
    scene = scene_from_dict(_tables(QS, **{"walls.target": 0.99, "walls.stability_check": True}))
    (root / "scene.toml").write_text(dump_scene(scene))
    cli = [sys.executable, "-m", "omm_coreshell.cli.main", "run", "--quiet"]
    subprocess.run(cli + [str(root / "scene.toml"), "--out", str(root / "straight")], check=True)
    return root, cli


@pytest.mark.parametrize("window", ["before-checksums", "before-checkpoint"])
def test_a_kill_inside_a_checkpoint_s_writes_resumes_exactly(checked_straight, tmp_path, window):
    """Killed after the 4th checkpoint's companions are written, before its checksums (the resume reads
    the checkpoint before; protocol.json must still hold that step's state) or before the checkpoint
    itself (the resume reads state.xml, of the new step): resumed, report.csv equals the straight run's
    byte for byte.  (protocol.json kept only the newest state: the first window failed to resume.)"""
    root, cli = checked_straight
    out = tmp_path / "killed"
    args = [window, "4", "run", str(root / "scene.toml"), "--quiet", "--out", str(out)]
    died = subprocess.run([sys.executable, "-c", _DIE_IN_CHECKPOINT, *args], capture_output=True, text=True)
    assert died.returncode == 9, died.stderr
    protocol = json.loads((out / "protocol.json").read_text())
    assert protocol["step"] == 300 and protocol["previous"]["step"] == 200
    done = subprocess.run(cli + ["--out", str(out), "--resume"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (root / "straight" / "report.csv").read_bytes() == (out / "report.csv").read_bytes()


@pytest.mark.parametrize(
    "protocol",
    [
        {"walls.protocol": "quasistatic", "walls.imperfection": "thermal", "walls.thermal_steps": 20},
        {"walls.protocol": "quasistatic", "walls.stability_check": True},
        {"walls.protocol": "adaptive"},
    ],
    ids=["quasistatic-thermal", "quasistatic-stability", "adaptive"],
)
def test_stopped_and_resumed_equals_straight(tmp_path, protocol):
    """A run stopped at a step limit and resumed equals the straight run, row for row and bit for bit,
    with thermal imperfections (the compiled integrator's noise depends on the seed and the step) and
    with the adaptive wall (its state saved beside the checkpoint)."""
    tables = _tables(QS, **{"walls.target": 0.99, "dynamics.temperature": 0.01, **protocol})
    if protocol["walls.protocol"] == "adaptive":
        del tables["walls"]["increment"]
        tables["run"].update(report_interval=100, trajectory_interval=500, checkpoint_interval=500)
    scene = scene_from_dict(tables)
    Run(scene, tmp_path / "a", progress=False).run()
    steps = 700 if "increment" not in tables["walls"] else 300
    first = Run(scene, tmp_path / "b", steps=steps, progress=False)
    assert isinstance(first, AdaptiveRun if protocol["walls.protocol"] == "adaptive" else QuasistaticRun)
    first.run()
    Run(None, tmp_path / "b", resume=True, progress=False).run()
    ra, rb = (tmp_path / "a" / "report.csv").read_bytes(), (tmp_path / "b" / "report.csv").read_bytes()
    assert len(ra.splitlines()) > 5 and ra == rb


@pytest.mark.slow
def test_events_file_lists_the_snaps_report_csv_flags(tmp_path):
    """A thin shell compressed quasistatically past its buckling snaps; events.csv has one row per
    row of report.csv flagged as an event, at its step, L/L0 and force, with energy released."""
    scene = scene_from_dict(
        {
            "shell": {"R0": 4.0, "L0": 10.0},
            "core": {"R_in": 3.4},
            "walls": {
                "v": -0.05,
                "target": 0.925,
                "protocol": "quasistatic",
                "increment": 0.004,
                "min_increment": 1e-4,
            },
            "dynamics": {"temperature": 0.0},
            "run": {"report_interval": 10, "trajectory_interval": 20, "checkpoint_interval": 10},
        }
    )
    out = Run(scene, tmp_path / "qs", progress=False).run()
    rep, ev = pd.read_csv(out / "report.csv"), pd.read_csv(out / "events.csv")
    flagged = rep[rep.event == 1]
    assert len(ev) >= 1 and len(ev) == len(flagged)
    assert list(ev.step) == list(flagged.step)
    assert np.allclose(ev.L_over_L0_after, flagged.L_over_L0, rtol=0, atol=1e-12)
    assert np.allclose(ev.F_after, flagged.F_wall, rtol=1e-12)
    assert (ev.released > 0).all() and (ev.L_over_L0_before > ev.L_over_L0_after).all()
    # killed after the first snap's checkpoint and before its events.csv: the resume writes it
    first = int(ev.step.iloc[0])
    Run(scene, tmp_path / "b", steps=first, progress=False).run()
    (tmp_path / "b" / "events.csv").unlink()
    Run(None, tmp_path / "b", resume=True, steps=first + 10, progress=False).run()
    back = pd.read_csv(tmp_path / "b" / "events.csv")
    assert list(back.step) == [first] and back.released.iloc[0] == ev.released.iloc[0]


def test_the_estimate_of_a_quasistatic_run_counts_its_first_increments(tmp_path):
    """`omm-coreshell info`'s estimate relaxes the first QUASISTATIC_TIMED increments from rest as the
    run does (the same relaxation, preconditioner and seeded imperfections): its evaluations per
    increment are the run's own, read from report.csv, and its count of increments is the distance to
    walls.target at the largest increment."""
    from omm_coreshell.run.estimate import QUASISTATIC_TIMED, estimate, format_seconds

    scene = scene_from_dict(QS)
    e = estimate(scene, timed=5, warmup=0)
    Run(scene, tmp_path / "q", progress=False).run()
    rep = pd.read_csv(tmp_path / "q" / "report.csv")
    first = rep.evaluations.iloc[1 : 1 + QUASISTATIC_TIMED]
    assert e.protocol == "quasistatic" and e.increment_evaluations == first.mean()
    assert e.increments == math.ceil((1 - 0.985) / 0.002)
    # the range if it buckles: the measured factors on the increments' time, the build once
    lo, hi = e.buckled_seconds
    rest = e.seconds - e.build_seconds
    assert lo - e.build_seconds == pytest.approx(7.0 * rest) and hi - e.build_seconds == pytest.approx(
        15.0 * rest
    )
    assert format_seconds(lo) in e.summary() and format_seconds(hi) in e.summary()


class _Driver:
    """A protocol driver's interface, with one array."""

    def __init__(self):
        self.state, self.held = {"index": 3}, {"ritz": np.arange(12.0).reshape(2, 3, 2)}

    def state_dict(self):
        return self.state

    def load_state_dict(self, data):
        self.state = data

    def arrays(self):
        return self.held

    def load_arrays(self, arrays):
        self.held = arrays


def test_protocol_state_keeps_the_driver_s_arrays_and_refuses_a_damaged_one(tmp_path):
    """The arrays come back bit for bit with the state of the same step; a cut one is refused with
    the file named, not resumed from."""
    from omm_coreshell.run.folder import RunFolderError
    from omm_coreshell.run.protocols import PROTOCOL_FILE, ProtocolState

    chk = tmp_path / "checkpoint.chk"
    ProtocolState(_Driver()).save_beside(chk, 700)
    back = _Driver()
    back.held = {}
    ProtocolState(back).load_beside(chk, 700)
    assert back.state == {"index": 3} and np.array_equal(back.held["ritz"], _Driver().held["ritz"])
    data = json.loads((tmp_path / PROTOCOL_FILE).read_text())
    data["arrays"]["ritz"]["float64"] = data["arrays"]["ritz"]["float64"][:-8]
    (tmp_path / PROTOCOL_FILE).write_text(json.dumps(data))
    with pytest.raises(RunFolderError, match=PROTOCOL_FILE.replace(".", r"\.")):
        ProtocolState(_Driver()).load_beside(chk, 700)


def test_a_protocol_state_changed_after_it_was_written_is_refused(tmp_path):
    """Each state in protocol.json carries the SHA-256 of its step, state and arrays: a number
    changed to another valid one (the increment's index, which resumed and ran on unnoticed) is
    refused; the previous state (kept for a run killed between the two writes) is checked too; a
    folder written before the checksum (no sha256) still resumes."""
    from omm_coreshell.run.folder import RunFolderError
    from omm_coreshell.run.protocols import PROTOCOL_FILE, ProtocolState

    chk = tmp_path / "checkpoint.chk"
    ProtocolState(_Driver()).save_beside(chk, 700)
    ProtocolState(_Driver()).save_beside(chk, 800)
    path = tmp_path / PROTOCOL_FILE
    data = json.loads(path.read_text())
    assert data["step"] == 800 and data["previous"]["step"] == 700
    for step in (800, 700):
        ProtocolState(_Driver()).load_beside(chk, step)  # both load as written
    for entry, step in ((data, 800), (data["previous"], 700)):
        damaged = json.loads(json.dumps(data))
        target = damaged if entry is data else damaged["previous"]
        target["state"]["index"] = 4
        path.write_text(json.dumps(damaged))
        with pytest.raises(RunFolderError, match=f"state of step {step} does not match its checksum"):
            ProtocolState(_Driver()).load_beside(chk, step)
    older = {k: v for k, v in data.items() if k not in ("sha256", "previous")}
    path.write_text(json.dumps(older))
    back = _Driver()
    ProtocolState(back).load_beside(chk, 800)
    assert back.state == {"index": 3}


_GOOD_STATE = {"index": 3, "dL": 0.01, "stiffness": None, "evaluations": 254, "events": [], "bound": None}


@pytest.mark.parametrize(
    "change, named",
    [
        ({"index": "a"}, "'index'"),
        ({"index": True}, "'index'"),
        ({"index": -4}, "'index'"),
        ({"dL": float("nan")}, "'dL'"),
        ({"dL": -1.0}, "dL = -1.0"),
        ({"dL": 1.0}, "dL = 1.0"),
        ({"bound": "x"}, "'bound'"),
        ({"seed": 2.5}, "'seed'"),
        ({"bogus": 1}, "'bogus'"),
        ({"events": [{"index": 1}]}, "L_before"),
        ({"events": "none"}, "'events'"),
    ],
)
def test_a_damaged_quasistatic_state_is_refused_with_its_field_named(tmp_path, change, named):
    """A state of the wrong type, not finite or out of range, written so (without a checksum; which
    resumed, and ran on, with the increment negative or the index a string) is refused by name."""
    from toys import Truss

    from omm_coreshell.run.folder import RunFolderError
    from omm_coreshell.run.protocols import PROTOCOL_FILE, ProtocolState
    from omm_coreshell.run.quasistatic import Quasistatic, QuasistaticSettings

    t = Truss()
    q = Quasistatic(
        t.context(), QuasistaticSettings(increment=0.05, min_increment=1e-3), lambda z: z, t.groups
    )
    (tmp_path / PROTOCOL_FILE).write_text(json.dumps({"step": 700, "state": _GOOD_STATE}))
    ProtocolState(q).load_beside(tmp_path / "checkpoint.chk", 700)  # the undamaged one loads
    assert q.progress.index == 3 and q.progress.dL == 0.01
    (tmp_path / PROTOCOL_FILE).write_text(json.dumps({"step": 700, "state": {**_GOOD_STATE, **change}}))
    with pytest.raises(RunFolderError, match=re.escape(named)):
        ProtocolState(q).load_beside(tmp_path / "checkpoint.chk", 700)


@pytest.mark.parametrize(
    "change", [{"mode": "fly"}, {"z": float("inf")}, {"history": [[1.0]]}, {"history": [["a", 2.0]]}]
)
def test_a_damaged_adaptive_state_is_refused(change):
    """The adaptive wall's state: a mode it does not know, a position not finite, a history of other
    than (L, F) pairs of numbers are refused; the state it wrote loads back equal."""
    from omm_coreshell.run.adaptive import AdaptiveSettings, AdaptiveWall

    settings = AdaptiveSettings(
        v=-0.05,
        update_interval=10,
        control_interval=100,
        temperature=0.01,
        friction=1.0,
        mass=10.0,
        n_beads=10,
        dt=1e-3,
    )
    wall = AdaptiveWall(settings, 10.0, lambda z: z, {"wall_moving": 5, "wall_fixed": 4})
    wall.control.history = [(9.0, 1.5), (8.9, 1.7)]
    saved = json.loads(json.dumps(wall.state_dict()))
    back = AdaptiveWall(settings, 10.0, lambda z: z, {"wall_moving": 5, "wall_fixed": 4})
    back.load_state_dict(saved)
    assert back.control == wall.control
    with pytest.raises(ValueError, match="'" + next(iter(change)) + "'"):
        back.load_state_dict({**saved, **change})


@pytest.mark.parametrize("protocol", ["quasistatic", "steady"])
def test_a_finished_compression_resumed_with_a_deeper_target_is_the_straight_run(tmp_path, protocol):
    """A finished run resumed with its scene less compressed (walls.target only) goes on from its
    checkpoint: its rows are those of one run straight to the new target, and its scene.toml holds
    the new target; a scene that differs in anything else is still refused."""
    tables = _tables(QS, **{"walls.target": 0.99})
    if protocol == "steady":
        tables = _tables(tables, **{"walls.protocol": "steady", "dynamics.temperature": 0.01})
        for key in ("increment",):
            tables["walls"].pop(key)
    Run(scene_from_dict(tables), tmp_path / "a", progress=False).run()
    deeper = scene_from_dict(_tables(tables, **{"walls.target": 0.98}))
    Run(deeper, tmp_path / "a", resume=True, progress=False).run()
    Run(deeper, tmp_path / "b", progress=False).run()
    a, b = (pd.read_csv(tmp_path / d / "report.csv") for d in "ab")
    assert len(a) == len(b) and a.L_over_L0.iloc[-1] < 0.985  # well past the first target
    pd.testing.assert_frame_equal(a, b)
    assert "target = 0.98" in (tmp_path / "a" / "scene.toml").read_text()
    other = scene_from_dict(_tables(tables, **{"walls.target": 0.97, "shell.ks": 1e5}))
    with pytest.raises(RunFolderError, match="in more than walls.target"):
        Run(other, tmp_path / "a", resume=True, progress=False)
    # a target the run has already passed would stop it at once under a scene.toml naming it
    passed = scene_from_dict(_tables(tables, **{"walls.target": 0.99}))
    reached = pd.read_csv(tmp_path / "a" / "report.csv").L_over_L0.iloc[-1]
    with pytest.raises(RunFolderError, match=rf"walls.target = 0.99 is not beyond L/L0 = {reached:.6g},"):
        Run(passed, tmp_path / "a", resume=True, progress=False)
    assert "target = 0.98" in (tmp_path / "a" / "scene.toml").read_text()
