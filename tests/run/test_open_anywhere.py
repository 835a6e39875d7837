"""Issue 14, "open a run anywhere": topology.pdb read by every reader, bad run arguments refused,
frame steps that survive OpenMM's DCD header rewrite past 2^31, a portable restart (state.xml)
for a resume on another platform, ``omm-coreshell info`` and ``--max-hours``."""

import json
import subprocess
import sys
import warnings
from functools import partial

import mdtraj as md
import numpy as np
import pytest
from openmm import app
from shells import SMALL, scene

from omm_coreshell import Run, build_system, dump_scene
from omm_coreshell.run.runner import RunArgumentError

CLI = [sys.executable, "-m", "omm_coreshell.cli.main"]


small = partial(scene, SMALL)


# 1. topology.pdb -------------------------------------------------------------------------------
def test_topology_pdb_is_read_whole_by_openmm_and_mdtraj(tmp_path):
    """Every bead of a ring has its own atom name, so OpenMM's PDB reader (one atom per name per
    residue) keeps them all; both readers find every bead at its built position (PDB: 1e-3 nm)."""
    scene = small(**{"run.steps": 10})
    out = Run(scene, tmp_path / "r", progress=False).run()
    built = build_system(scene)
    n = built.lattice.n_beads
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # "duplicate atom" is a UserWarning
        pdb = app.PDBFile(str(out / "topology.pdb"))
    assert pdb.topology.getNumAtoms() == n
    x = np.array(pdb.getPositions(asNumpy=True)._value)
    assert np.abs(x - built.positions).max() < 1e-3
    assert all(a.element.symbol == "C" for a in pdb.topology.atoms())
    assert pdb.topology.getNumBonds() == len(built.lattice.bonds)
    traj = md.load(str(out / "topology.pdb"))
    assert traj.n_atoms == n and np.abs(traj.xyz[0] - built.positions).max() < 1e-3
    for res in built.topology.residues():
        names = [a.name for a in res.atoms()]
        assert len(set(names)) == len(names) and max(map(len, names)) <= 4


def test_atom_names_stay_unique_and_short_for_large_rings():
    from omm_coreshell.model.forces import bead_name

    names = [bead_name(i) for i in range(36**3)]
    assert len(set(names)) == len(names) and max(map(len, names)) <= 4
    assert names[0] == "C0" and names[35] == "CZ" and names[36] == "C10"


# 2. bad arguments ------------------------------------------------------------------------------
def test_bad_run_arguments_are_refused_in_the_api(tmp_path):
    from omm_coreshell.run.runner import RunArgumentError

    scene = small(**{"run.steps": 100})
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    with pytest.raises(RunArgumentError, match="is a file, not a folder"):
        Run(scene, afile, progress=False)
    with pytest.raises(RunArgumentError, match="is a file, not a folder"):
        Run(scene, afile / "sub", progress=False)
    for steps in (0, -5):
        with pytest.raises(RunArgumentError, match=f"steps must be a positive number of steps, got {steps}"):
            Run(scene, tmp_path / "r", steps=steps, progress=False)
    assert not (tmp_path / "r").exists()
    assert afile.read_text() == "not a folder"


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--steps", "-5"], "argument --steps: must be at least 1 and at most 2^62, got -5"),
        (["--steps", "0"], "argument --steps: must be at least 1 and at most 2^62, got 0"),
        ("file", "is a file, not a folder"),
    ],
    ids=["negative-steps", "zero-steps", "out-is-a-file"],
)
def test_bad_run_arguments_exit_2_with_a_message(tmp_path, extra, message):
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(small(**{"run.steps": 100})))
    out = tmp_path / "o"
    if extra == "file":
        out.write_text("x")
        extra = []
    res = subprocess.run(
        CLI + ["run", str(path), "--out", str(out), "--quiet", *extra], capture_output=True, text=True
    )
    assert res.returncode == 2, res.stderr
    assert message in res.stderr and "Traceback" not in res.stderr and "finished" not in res.stdout


# 4. frame steps past 2^31 ----------------------------------------------------------------------
def _patch_header(dcd, first, interval, last):
    """Write the DCD header's first step, interval and last step as int32, wrapping as C does."""
    import struct

    def i32(v):
        return (v + 2**31) % 2**32 - 2**31

    with open(dcd, "r+b") as fh:
        fh.seek(12)
        fh.write(struct.pack("<3i", i32(first), i32(interval), i32(last)))


@pytest.mark.parametrize(
    "header",
    [
        # OpenMM's own rewrite once first_step + n * interval passes 2^31: first 1, interval 1
        lambda n: (1, 1, n),
        # a header holding steps past 2^31 (wrapped into int32)
        lambda n: (2**31 + 200, 2**31 + 7, 2**31 + 200 + (n - 1) * (2**31 + 7)),
    ],
    ids=["openmm-rewrite", "wrapped"],
)
def test_frame_steps_do_not_come_from_the_dcd_header(tmp_path, header):
    """Frame steps come from the frame's index and run.trajectory_interval: a DCD header rewritten
    as OpenMM rewrites it past 2^31 steps changes no step the package reads, and a resume still
    cuts and continues the trajectory."""
    from omm_coreshell.analysis.pipeline import iter_frames
    from omm_coreshell.run.folder import dcd_layout, frame_step
    from omm_coreshell.run.release import find_start, reached_range

    scene = small(**{"run.steps": 1000, "run.checkpoint_interval": 500})
    out = Run(scene, tmp_path / "r", steps=900, progress=False).run()
    dcd = out / "trajectory.dcd"
    n = dcd_layout(dcd)["n_frames"]
    assert n == 4
    _patch_header(dcd, *header(n))
    assert [step for _, step, _ in iter_frames(out)] == [200, 400, 600, 800]
    assert reached_range(out)[2] == 900
    start = find_start(out, scene.L_over_L0(400 * scene.dynamics.dt))
    assert (start.kind, start.step, start.frame) == ("frame", 400, 1)
    assert frame_step(0, 200, 450) == 600
    # a resume from the checkpoint at 900 (a stale frame past it would be cut) continues the file
    Run(None, out, resume=True, progress=False).run()
    traj = md.load(str(dcd), top=str(out / "topology.pdb"))
    assert traj.n_frames == 5
    assert [step for _, step, _ in iter_frames(out)] == [200, 400, 600, 800, 1000]


# 3 and 5. a resume on another platform: state.xml ------------------------------------------------
def _positions(context):
    return context.getState(positions=True).getPositions(asNumpy=True)._value


def test_resume_moves_between_platforms_through_state_xml(tmp_path):
    """A CPU run stopped at step 600, resumed on Reference to 1000, then on CPU to the end: each
    switch continues from state.xml (the checkpoint is platform specific) with a warning, the state
    right after the switch is state.xml's exactly, and the report continues at the right steps with
    no gap or duplicate."""
    import openmm

    from omm_coreshell.model.scene import load_scene
    from omm_coreshell.run.folder import read_status
    from omm_coreshell.run.restart import PortableResumeWarning, load_state

    scene = small(**{"run.steps": 1500, "run.platform": "CPU"})
    straight = Run(scene, tmp_path / "straight", progress=False).run()
    out = tmp_path / "moved"
    Run(scene, out, steps=600, progress=False).run()
    saved = load_state(out / "state.xml")
    assert saved.getStepCount() == 600
    first = Run(None, out, resume=True, platform="Reference", steps=1000, progress=False)
    with pytest.warns(PortableResumeWarning, match="not bitwise identical"):
        first._start()
    try:
        assert first.simulation.currentStep == 600
        assert first.simulation.context.getPlatform().getName() == "Reference"
        assert np.array_equal(_positions(first.simulation.context), saved.getPositions(asNumpy=True)._value)
        v = first.simulation.context.getState(velocities=True).getVelocities(asNumpy=True)._value
        assert np.array_equal(v, saved.getVelocities(asNumpy=True)._value)
        assert (
            first.simulation.context.getParameter("wall_moving_z") == saved.getParameters()["wall_moving_z"]
        )
    finally:
        first._close()
    with pytest.warns(PortableResumeWarning):
        Run(None, out, resume=True, platform="Reference", steps=1000, progress=False).run()
    assert load_scene(out / "scene.toml").run.platform == "Reference"  # where the checkpoint now is
    with pytest.warns(PortableResumeWarning, match="on CPU"):
        Run(None, out, resume=True, platform="CPU", progress=False).run()
    import pandas as pd

    ra, rb = pd.read_csv(straight / "report.csv"), pd.read_csv(out / "report.csv")
    assert list(rb.step) == list(ra.step) == list(range(50, 1501, 50))
    assert np.array_equal(rb.time, ra.time) and np.isfinite(rb.values).all()
    # up to the first switch the run is the straight one, bit for bit
    before = ra.step <= 600
    assert np.array_equal(ra[before].values, rb[before].values)
    assert md.load(str(out / "trajectory.dcd"), top=str(out / "topology.pdb")).n_frames == 7
    status = read_status(out)
    assert status["status"] == "finished" and status["step"] == 1500
    assert [(r["step"], r["from"], r["to"]) for r in status["resumes"]] == [
        (600, "CPU", "Reference"),
        (1000, "Reference", "CPU"),
    ]
    # a resume on the same platform still uses the exact checkpoint, without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", PortableResumeWarning)
        again = Run(None, out, resume=True, steps=1600, progress=False)
        again.run()
    assert again.restored.source == "checkpoint"
    assert isinstance(saved, openmm.State)


def test_cli_resume_on_another_platform(tmp_path):
    """``--resume --platform Reference`` of a CPU run: no OpenMMException; it continues from state.xml
    and says that the resume is not bitwise identical."""
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(small(**{"run.steps": 600, "run.platform": "CPU"})))
    out = tmp_path / "o"
    res = subprocess.run(
        CLI + ["run", str(path), "--out", str(out), "--steps", "300", "--quiet"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    res = subprocess.run(
        CLI + ["run", "--out", str(out), "--resume", "--platform", "Reference", "--quiet"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "not bitwise identical" in res.stderr and "note:" in res.stderr
    assert json.loads((out / "status.json").read_text())["step"] == 600


def test_sweep_point_on_other_hardware_resumes_from_state_xml(tmp_path):
    """A sweep point whose checkpoint does not load here (written on another platform or machine)
    resumes from state.xml through the same path as ``run --resume``."""
    from omm_coreshell.model.scene import scene_to_dict
    from omm_coreshell.run.folder import read_status, write_status
    from omm_coreshell.run.platform import make_context
    from omm_coreshell.sweep.execute import run_point

    scene = small(**{"run.steps": 900, "run.platform": "CPU", "run.threads": 1})
    folder = tmp_path / "point"
    Run(scene, folder, steps=600, progress=False).run()
    write_status(folder, "interrupted", 600, "as if the job ended")
    # a checkpoint this platform cannot load: one of the Reference platform, with its checksum (as the
    # machine that wrote it writes it)
    from omm_coreshell.run.integrity import write_checksums

    data = make_context(build_system(scene), "Reference").createCheckpoint()
    write_checksums(folder / "checkpoint.chk", data)
    (folder / "checkpoint.chk").write_bytes(data)
    with pytest.warns(UserWarning, match="not bitwise identical"):
        result = run_point(str(folder), scene_to_dict(scene))
    assert result["status"] == "finished", result["error"]
    status = read_status(folder)
    assert status["status"] == "finished" and status["step"] == 900
    assert "different Platform" in status["resumes"][0]["reason"]
    import pandas as pd

    assert list(pd.read_csv(folder / "report.csv").step) == list(range(50, 901, 50))


# 7. --max-hours ----------------------------------------------------------------------------------
def test_max_hours_stops_cleanly_and_resumes_bitwise(tmp_path):
    """A tiny time limit: the run stops at a report step, checkpointed, status 'interrupted' with how
    to resume; the resume finishes it with the report and trajectory of an uninterrupted run."""
    import pandas as pd

    from omm_coreshell.run.folder import read_status
    from omm_coreshell.run.restart import TimeLimitReached

    scene = small(**{"run.steps": 1500})
    straight = Run(scene, tmp_path / "straight", progress=False).run()
    out = tmp_path / "limited"
    with pytest.raises(TimeLimitReached) as err:
        Run(scene, out, max_hours=1e-9, progress=False).run()
    step = err.value.step
    assert 0 < step < 1500 and step % 50 == 0  # at the first report step past the limit
    status = read_status(out)
    assert status["status"] == "interrupted" and status["step"] == step
    assert "time limit" in status["message"] and "--resume" in status["message"]
    assert (out / "checkpoint.chk").exists() and (out / "state.xml").exists()
    with pytest.raises(RunArgumentError, match="max_hours must be a positive"):
        Run(None, out, resume=True, max_hours=0, progress=False)
    Run(None, out, resume=True, progress=False).run()
    ra, rb = pd.read_csv(straight / "report.csv"), pd.read_csv(out / "report.csv")
    assert list(ra.step) == list(rb.step) and np.array_equal(ra.values, rb.values)
    ta = md.load(str(straight / "trajectory.dcd"), top=str(straight / "topology.pdb"))
    tb = md.load(str(out / "trajectory.dcd"), top=str(out / "topology.pdb"))
    assert ta.n_frames == tb.n_frames == 7 and np.array_equal(ta.xyz, tb.xyz)
    assert read_status(out)["status"] == "finished"


def test_cli_max_hours_exits_75_and_documents_it(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(small(**{"run.steps": 600})))
    out = tmp_path / "o"
    res = subprocess.run(
        CLI + ["run", str(path), "--out", str(out), "--quiet", "--max-hours", "1e-9"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 75, res.stderr
    assert "time limit" in res.stderr and "--resume" in res.stderr and "Traceback" not in res.stderr
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
    res = subprocess.run(
        CLI + ["run", "--out", str(out), "--resume", "--quiet"], capture_output=True, text=True
    )
    assert res.returncode == 0 and json.loads((out / "status.json").read_text())["step"] == 600
    helptext = subprocess.run(CLI + ["run", "--help"], capture_output=True, text=True).stdout
    assert "--max-hours" in helptext and "75" in helptext


def test_sweep_point_stops_at_the_deadline_and_resumes(tmp_path, monkeypatch):
    """A point not started by the sweep's deadline waits; one running at it stops, checkpointed and
    'interrupted' (no error.txt); the next sweep finishes it."""
    import time
    from types import SimpleNamespace

    from omm_coreshell.model.scene import scene_to_dict
    from omm_coreshell.run import restart
    from omm_coreshell.run.folder import read_status
    from omm_coreshell.sweep.execute import run_point

    scene = small(**{"run.steps": 900, "run.threads": 1})
    folder = tmp_path / "point"
    late = run_point(str(folder), scene_to_dict(scene), deadline=time.time() - 1)
    assert late["status"] == "interrupted" and not (folder / "scene.toml").exists()
    # the point starts an hour before the deadline; the run's clock then jumps past it
    monkeypatch.setattr(restart, "time", SimpleNamespace(time=lambda: 1e30))
    stopped = run_point(str(folder), scene_to_dict(scene), deadline=time.time() + 3600)
    monkeypatch.undo()
    assert stopped["status"] == "interrupted" and read_status(folder)["status"] == "interrupted"
    assert not (folder / "error.txt").exists()
    done = run_point(str(folder), scene_to_dict(scene))
    assert done["status"] == "finished" and read_status(folder)["step"] == 900


# 6. info -----------------------------------------------------------------------------------------
def test_info_reports_counts_and_a_rate(tmp_path):
    from omm_coreshell.run.estimate import estimate

    scene = small(**{"run.steps": 1234})
    built = build_system(scene)
    est = estimate(scene, timed=20, warmup=5)
    assert (est.n_beads, est.n_bonds, est.n_angles) == (
        built.lattice.n_beads,
        len(built.lattice.bonds),
        len(built.lattice.angles),
    )
    assert est.steps == 1234 and est.platform == scene.run.platform
    assert est.rate > 0 and est.seconds > 0 and est.n_reports == 1234 // 50
    assert estimate(scene, steps=500, platform="Reference", timed=10, warmup=0).steps == 500
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(scene))
    res = subprocess.run(CLI + ["info", str(path), "--timed-steps", "20"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert f"beads: {built.lattice.n_beads:,}" in res.stdout and "steps to run: 1,234" in res.stdout
    assert "steps/s" in res.stdout and "memory" in res.stdout and not (tmp_path / "o").exists()


def test_release_from_a_checkpoint_of_other_hardware_uses_state_xml(tmp_path):
    """A compression run whose checkpoint does not load here is released from its state.xml (the
    same step, exact positions and velocities), not from a frame."""
    from omm_coreshell.run.platform import make_context
    from omm_coreshell.run.release import find_start
    from omm_coreshell.run.restart import load_state

    scene = small(**{"run.steps": 600, "run.platform": "CPU"})
    out = Run(scene, tmp_path / "r", progress=False).run()
    from omm_coreshell.run.integrity import write_checksums

    data = make_context(build_system(scene), "Reference").createCheckpoint()
    write_checksums(out / "checkpoint.chk", data)  # as the machine that wrote it writes it
    (out / "checkpoint.chk").write_bytes(data)
    start = find_start(out, scene.L_over_L0(600 * scene.dynamics.dt))
    saved = load_state(out / "state.xml")
    assert (start.kind, start.step) == ("checkpoint", 600) and "state.xml" in start.describe()
    assert np.array_equal(start.positions, saved.getPositions(asNumpy=True)._value)
    assert np.array_equal(start.velocities, saved.getVelocities(asNumpy=True)._value)
