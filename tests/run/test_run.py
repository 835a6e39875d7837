"""The runner and its run folder: resume after a kill, no silent overwrite, blow-up
reports, trajectory round trip, the CLI, and OpenMM's own Simulation with our reporters."""

import json
import signal
import subprocess
import sys
import time
from functools import partial

import mdtraj as md
import numpy as np
import pandas as pd
import pytest
from openmm import app
from shells import SMALL, scene

from omm_coreshell import (
    CSVReporter,
    Run,
    RunFolderError,
    SimulationBlowup,
    WallReporter,
    build_system,
    dump_scene,
    get_platform,
    make_integrator,
)
from omm_coreshell.run.sampling import COLUMNS

small = partial(scene, SMALL)


def test_report_columns_and_trajectory_round_trip(tmp_path):
    scene = small(**{"run.steps": 1000})
    out = Run(scene, tmp_path / "r", progress=False).run()
    rep = pd.read_csv(out / "report.csv")
    for name in (
        "step",
        "time",
        "L",
        "L_over_L0",
        "E_stretch",
        "E_bend",
        "E_wca",
        "E_core",
        "E_wall",
        "E_kinetic",
        "E_total",
        "F_wall",
        "F_wall_fixed",
        "temperature",
    ):
        assert name in rep.columns
    assert list(rep.step) == list(range(50, 1001, 50))
    # L = L0 + v t, and the energy columns add up
    assert np.allclose(rep.L, scene.shell.length + scene.walls.v * rep.time)
    parts = rep[["E_stretch", "E_bend", "E_wca", "E_core", "E_wall", "E_clamp"]].sum(axis=1)
    assert np.allclose(parts, rep.E_potential) and np.allclose(rep.E_potential + rep.E_kinetic, rep.E_total)
    traj = md.load(out / "trajectory.dcd", top=out / "topology.pdb")
    assert traj.n_atoms == scene.shell.n_beads and traj.n_frames == 5
    # topology.pdb holds the built shell in sigma (= nm, mdtraj's unit), as the DCD does
    pdb = md.load(out / "topology.pdb")
    assert np.abs(pdb.xyz[0] - build_system(scene).positions).max() < 1e-3
    assert traj.topology.n_bonds == len(build_system(scene).lattice.bonds)
    assert json.loads((out / "status.json").read_text())["status"] == "finished"
    # the shell's length in the report is the end rings' distance in the last frame
    lo, hi = build_system(scene).lattice.end_rings
    assert rep.L_shell.iloc[-1] == pytest.approx(
        traj.xyz[-1, hi, 2].mean() - traj.xyz[-1, lo, 2].mean(), abs=1e-5
    )


def test_resumed_run_equals_uninterrupted(tmp_path):
    """Stopped at a step that is no checkpoint, then resumed: the rows and frames written after
    the last checkpoint are dropped and written again, and everything equals one straight run."""
    scene = small(**{"run.steps": 1500})
    a = Run(scene, tmp_path / "a", progress=False).run()
    b = tmp_path / "b"
    Run(scene, b, steps=1000, progress=False).run()  # leaves a checkpoint at step 1000
    # as if killed at step 1130 after writing rows and a frame past a checkpoint at 900
    Run(scene, tmp_path / "c", steps=900, progress=False).run()
    c = tmp_path / "c"
    with open(c / "report.csv", "a") as fh:
        fh.write("950,0.475,1,2,3\n1000,0.5,1,2")  # a full stale row and one cut mid-write
    Run(None, c, resume=True, progress=False).run()
    Run(None, b, resume=True, progress=False).run()
    ra = pd.read_csv(a / "report.csv")
    for other in (b, c):
        rb = pd.read_csv(other / "report.csv")
        assert list(rb.step) == list(ra.step)
        assert np.abs(ra.values - rb.values).max() < 1e-9
        ta = md.load(a / "trajectory.dcd", top=a / "topology.pdb")
        tb = md.load(other / "trajectory.dcd", top=other / "topology.pdb")
        assert ta.n_frames == tb.n_frames == 7
        assert np.abs(ta.xyz - tb.xyz).max() < 1e-6


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill", "ctrl-c"])
def test_stopped_process_resumes(tmp_path, sig):
    """Stop a real CLI run mid-run, resume it, compare with a straight run.  SIGKILL leaves the
    periodic checkpoints; Ctrl-C (SIGINT) exits with 130, says how to resume, records 'interrupted'
    and checkpoints where it stopped."""
    scene = small(**{"run.steps": 3000, "run.report_interval": 20, "run.checkpoint_interval": 200})
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(scene))
    cli = [sys.executable, "-m", "omm_coreshell.cli.main", "run", str(path), "--quiet"]
    subprocess.run(cli + ["--out", str(tmp_path / "straight")], check=True, capture_output=True)
    proc = subprocess.Popen(
        cli + ["--out", str(tmp_path / "stopped")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    report = tmp_path / "stopped" / "report.csv"
    deadline = time.time() + 300
    while (
        proc.poll() is None
        and time.time() < deadline
        and (not report.exists() or len(report.read_text().splitlines()) < 40)
    ):
        time.sleep(0.02)
    assert proc.poll() is None and report.exists(), f"the run ended or stalled early: {proc.communicate()[1]}"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    rows_at_stop = len(report.read_text().splitlines()) - 1
    assert 0 < rows_at_stop < 150, "the stop must land mid-run"
    status = json.loads((tmp_path / "stopped" / "status.json").read_text())
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "--resume" in err
        assert status["status"] == "interrupted" and 0 < status["step"] < 3000
    else:  # killed: status.json still says running, at the last periodic checkpoint
        assert status["status"] == "running" and status["step"] % 200 == 0
        assert 200 <= status["step"] <= 20 * rows_at_stop
    done = subprocess.run(
        cli[:4] + ["--out", str(tmp_path / "stopped"), "--resume", "--quiet"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    ra = pd.read_csv(tmp_path / "straight" / "report.csv")
    rb = pd.read_csv(report)
    assert list(ra.step) == list(rb.step)
    assert np.abs(ra.values - rb.values).max() < 1e-9


def test_folder_with_a_run_is_not_overwritten(tmp_path):
    scene = small(**{"run.steps": 100})
    Run(scene, tmp_path / "r", progress=False).run()
    before = (tmp_path / "r" / "report.csv").read_bytes()
    with pytest.raises(RunFolderError, match="already holds a run"):
        Run(scene, tmp_path / "r", progress=False)
    assert (tmp_path / "r" / "report.csv").read_bytes() == before
    with pytest.raises(RunFolderError, match="differs"):
        Run(small(**{"core.R_in": 2.5}), tmp_path / "r", resume=True, progress=False)
    with pytest.raises(RunFolderError, match="no run to resume"):
        Run(scene, tmp_path / "empty", resume=True, progress=False)
    Run(scene, tmp_path / "r", overwrite=True, steps=200, progress=False).run()
    assert len(pd.read_csv(tmp_path / "r" / "report.csv")) == 4


def test_blowup_names_time_term_and_cause(tmp_path):
    """dt far beyond the lattice's stability limit: the run stops with when, which term and why,
    and the checkpoint of step 0 (the last good one) is kept."""
    scene = small(**{"dynamics.dt": 0.02, "run.steps": 2000, "run.report_interval": 10})
    with pytest.raises(SimulationBlowup) as err:
        Run(scene, tmp_path / "r", progress=False).run()
    msg = str(err.value)
    assert "blew up at step" in msg and "dt" in msg
    assert err.value.step <= 2000
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert status["status"] == "failed" and "checkpoint is kept" in status["message"]
    assert (tmp_path / "r" / "checkpoint.chk").stat().st_size > 0


def test_cli_help_and_errors(tmp_path):
    cli = [sys.executable, "-m", "omm_coreshell.cli.main"]
    helptext = subprocess.run(cli + ["run", "--help"], capture_output=True, text=True).stdout
    for option in ("--out", "--steps", "--platform", "--resume", "--overwrite"):
        assert option in helptext
    bad = tmp_path / "bad.toml"
    bad.write_text("[shell]\nR0 = 10.0\nL0 = 100.0\nt = -1.0\n[walls]\n")
    res = subprocess.run(
        cli + ["run", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True
    )
    assert res.returncode == 2 and "shell.t: must be positive" in res.stderr
    good = tmp_path / "good.toml"
    good.write_text(dump_scene(small(**{"run.steps": 10})))
    res = subprocess.run(
        cli + ["run", str(good), "--out", str(tmp_path / "o"), "--platform", "Metal"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2 and "must be one of" in res.stderr


def test_cli_imports_only_the_subcommand_it_runs():
    """`--help` lists every subcommand, each subcommand parses its own options, and parsing `run`
    imports none of the analysis stack (pandas, matplotlib, scipy), which other subcommands need."""
    code = (
        "import sys; from omm_coreshell.cli import main as cli; "
        "a = cli.parse_args(['run', 's.toml', '--out', 'o']); "
        "print(a.command, a.scene, [m for m in ('pandas', 'matplotlib', 'scipy') if m in sys.modules])"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["run", "s.toml", "[]"]
    helptext = subprocess.run(
        [sys.executable, "-m", "omm_coreshell.cli.main", "--help"], capture_output=True, text=True, check=True
    ).stdout
    from omm_coreshell.cli import main as cli

    assert "run" in cli.SUBCOMMANDS
    for name in cli.SUBCOMMANDS:
        assert name in helptext
    assert cli.parse_args(["analyze", "DIR", "--every", "3"]).every == 3
    assert cli.parse_args(["sweep", "s.toml", "--out", "o"]).command == "sweep"
    with pytest.raises(SystemExit):
        cli.parse_args(["analyze"])  # its required DIR is known only once its module is read


def test_unavailable_platform_is_a_clear_error():
    with pytest.raises(RuntimeError, match="not available here; available: Reference"):
        get_platform("HIP")


def test_openmm_simulation_with_package_reporters(tmp_path):
    """A script can drive OpenMM's own Simulation with our reporters, and change a live parameter."""
    scene = small()
    built = build_system(scene)
    platform, props = get_platform("CPU")
    sim = app.Simulation(built.topology, built.system, make_integrator(scene), platform, props)
    sim.context.setPositions(built.positions)
    WallReporter.for_scene(built).attach(sim)
    with CSVReporter(tmp_path / "report.csv", built, 100) as rep:
        sim.reporters.append(rep)
        sim.step(400)
        e_before = rep.last["E_bend"]
        sim.context.setParameter("shell_kb", 2 * scene.shell.bending_stiffness)
        sim.reporters.remove(rep)
        st = sim.context.getState(getEnergy=True, groups={built.groups["bend"]})
    assert st.getPotentialEnergy()._value == pytest.approx(2 * e_before, rel=1e-3)
    rows = pd.read_csv(tmp_path / "report.csv")
    assert list(rows.columns) == [c[0] for c in COLUMNS] and len(rows) == 4
    # the wall moved with the driver: z at step 400 is z0 + v (t + chunk/2)
    z = sim.context.getParameter("wall_moving_z")
    dt, chunk = scene.dynamics.dt, scene.walls.update_interval
    assert z == pytest.approx(built.wall_z0[1] + scene.walls.v * (400 + chunk / 2) * dt)


def test_wall_chunks_change_the_force_little(tmp_path):
    """The wall moves in chunks of walls.update_interval steps, held at each chunk's mid-time.
    Without noise (T = 0) and at a rate 500 times the study's, the chunked wall's force departs from
    the per-step wall's by less than 1% of the force at interval 10 (the default; measured 0.64%),
    and the error grows with the chunk (measured 7% at interval 100): it scales with |v| interval."""
    forces = {}
    for interval in (1, 10, 100):
        scene = small(
            **{
                "walls.update_interval": interval,
                "dynamics.temperature": 0.0,
                "run.steps": 2000,
                "walls.v": -0.05,
            }
        )
        out = Run(scene, tmp_path / f"i{interval}", progress=False).run()
        forces[interval] = pd.read_csv(out / "report.csv").F_wall.to_numpy()
    assert forces[1][-1] > 200  # compressed (the wall has moved 0.05 sigma)
    error = {k: np.abs(forces[k] - forces[1]).max() / np.abs(forces[1]).max() for k in (10, 100)}
    assert error[10] < 0.01
    assert error[100] > 3 * error[10]
