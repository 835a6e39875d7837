"""scripts/slow_run_progress.py, the figures and tables of a long quasistatic run (docs/results.md):
its rows are report.csv's, it writes nothing into the run folder, and its mode tables are those the
analysis writes into a run folder (read here on a second copy, with ``omm-coreshell analyze``'s
function); a finished run's files carry no ``_so_far``.  And scripts/shell_sequence.py's frames."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from omm_coreshell import Run, scene_from_dict
from omm_coreshell.analysis.pipeline import analyze_run

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "slow_run_progress.py"
QS = {
    "shell": {"R0": 4.0, "L0": 8.0, "t": 0.46, "excluded_volume": False},
    "walls": {"v": -0.05, "target": 0.985, "protocol": "quasistatic", "increment": 0.002},
    "dynamics": {"temperature": 0.0},
    "run": {"platform": "Reference", "report_interval": 100, "trajectory_interval": 200},
}


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("qs") / "run"
    Run(scene_from_dict(QS), folder, progress=False).run()
    return folder


def _script(*args, name: str = SCRIPT.name) -> subprocess.CompletedProcess:
    """Run scripts/NAME (slow_run_progress.py by default) with ``args``."""
    path = SCRIPT.parent / name
    return subprocess.run([sys.executable, str(path), *map(str, args)], capture_output=True, text=True)


def test_a_finished_run_s_results(tmp_path, finished):
    before = {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()}
    out = tmp_path / "out"
    r = _script(finished, out, "--modes")
    assert r.returncode == 0, r.stderr
    assert {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()} == before
    report = pd.read_csv(finished / "report.csv")
    progress = pd.read_csv(out / "progress.csv")
    assert len(progress) == len(report)
    assert (progress.L_over_L0 - report.L_over_L0).abs().max() < 1e-6
    assert progress.evaluations.sum() == report.evaluations.sum()
    names = {p.name for p in out.iterdir()}
    assert {"modes.csv", "mode_order.csv", "shells.png", "response.png", "transitions.csv"} <= names
    assert not [n for n in names if "_so_far" in n]
    copy = tmp_path / "copy"
    shutil.copytree(finished, copy)
    modes = analyze_run(copy, pictures=False)
    written = pd.read_csv(out / "modes.csv")
    assert list(written.step) == list(modes.step) and len(modes) > 1
    assert (written.L_over_L0 - modes.L_over_L0).abs().max() < 1e-5


def test_a_running_run_s_files_say_so_far(tmp_path, finished):
    running = tmp_path / "running"
    shutil.copytree(finished, running)
    status = json.loads((running / "status.json").read_text())
    (running / "status.json").write_text(json.dumps({**status, "status": "running"}))
    out = tmp_path / "out"
    assert _script(running, out, "--modes").returncode == 0
    names = {p.name for p in out.iterdir()}
    assert {"modes_so_far.csv", "mode_order_so_far.csv", "response_so_far.png"} <= names
    assert "modes.csv" not in names


def test_a_steady_run_is_refused_by_name(tmp_path):
    folder = tmp_path / "steady"
    folder.mkdir()
    (folder / "report.csv").write_text("step,L_over_L0\n0,1.0\n")
    (folder / "status.json").write_text('{"status": "finished"}')
    r = _script(folder, tmp_path / "out")
    assert r.returncode != 0 and "not a quasistatic run" in r.stderr


def test_shell_sequence_draws_the_frames_nearest_each_length(tmp_path, finished):
    """scripts/shell_sequence.py: the frame drawn for each L/L0 asked for is the one whose row is
    nearest it (the rows read here with pandas), its positions those of the trajectory."""
    import mdtraj as md
    import numpy as np

    sys.path.insert(0, str(SCRIPT.parent))
    from shell_sequence import frames_nearest

    report = pd.read_csv(finished / "report.csv").set_index("step")
    every = QS["run"]["trajectory_interval"]
    traj = md.load(str(finished / "trajectory.dcd"), top=str(finished / "topology.pdb"))
    frame_L = np.array([report.L_over_L0[every * (k + 1)] for k in range(traj.n_frames)])
    at = [1.0, 0.995, 0.99, 0.985]
    picked = frames_nearest(finished, at)
    for a, (L, x) in zip(at, picked):
        k = int(np.argmin(np.abs(frame_L - a)))
        assert L == pytest.approx(frame_L[k], abs=1e-12)
        assert np.allclose(x, traj.xyz[k], atol=1e-6)
    r = _script(finished, tmp_path / "seq.png", "--at", *at, name="shell_sequence.py")
    assert r.returncode == 0 and (tmp_path / "seq.png").stat().st_size > 10_000, r.stderr
    assert (
        "must lie in (0, 1]"
        in _script(finished, tmp_path / "x.png", "--at", 2, name="shell_sequence.py").stderr
    )
