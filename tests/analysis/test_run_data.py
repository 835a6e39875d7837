"""open_run: a run folder as one object; each property against the folder's files read here with
their own readers (tomllib/load_scene, json, pandas, mdtraj), the modes cache against analyze_run,
and the plots against the arrays they were given.

The run: the shared short compression (tests/shells.py THIN, the ``thin_compression`` fixture): R0 = 4,
L0 = 20 over a core with a 1-sigma gap, compressed at v = -0.2 to L/L0 = 0.94, a frame every 1000
steps; read here, changed only in copies."""

import json
import os
import shutil

import matplotlib
import mdtraj as md
import numpy as np
import pandas as pd
import pytest

from omm_coreshell import RunData, RunFolderError, load_scene, open_run
from omm_coreshell.analysis.pipeline import mode_columns
from omm_coreshell.analysis.plot import new_figure
from omm_coreshell.run.folder import truncate_report


@pytest.fixture(scope="module")
def folder(thin_compression):
    return thin_compression[0]


@pytest.fixture
def copy(folder, tmp_path):
    """A copy of the run folder that a test may change."""
    return shutil.copytree(folder, tmp_path / "run")


def test_properties_are_the_folders_files(folder):
    run = open_run(folder)
    assert isinstance(run, RunData) and run.path == folder
    assert run.scene == load_scene(folder / "scene.toml")
    assert run.status == json.loads((folder / "status.json").read_text())
    assert run.status["status"] == "finished"
    pd.testing.assert_frame_equal(run.report, pd.read_csv(folder / "report.csv"))
    traj = md.load(str(folder / "trajectory.dcd"), top=str(folder / "topology.pdb"))
    every = run.scene.run.trajectory_interval
    n = run.scene.n_steps // every
    assert run.n_frames == traj.n_frames == n
    np.testing.assert_array_equal(run.steps, every * np.arange(1, n + 1))
    # one frame read alone, then from the whole trajectory once it is loaded
    for k in (0, 3, -1):
        np.testing.assert_array_equal(run.positions(k), traj.xyz[k].astype(float))
    np.testing.assert_array_equal(run.trajectory.xyz, traj.xyz)
    for k in (0, -1):
        np.testing.assert_array_equal(run.positions(k), traj.xyz[k].astype(float))
    with pytest.raises(IndexError):
        run.positions(n)
    rows = pd.read_csv(folder / "report.csv")
    last = rows.loc[rows["step"] == every * n, "L_over_L0"].iloc[0]
    assert run.L_over_L0(-1) == last


def test_the_report_is_read_again_when_it_changes(copy):
    run = open_run(copy)
    full = len(run.report)
    truncate_report(copy / "report.csv", 1000)  # a resume cuts the report back like this
    kept = 1000 // run.scene.run.report_interval
    assert len(run.report) == kept and full > kept
    assert run.report["step"].max() == 1000


def test_modes_computed_once_then_read_until_the_trajectory_changes(copy):
    run = open_run(copy)
    assert not (copy / "modes.csv").exists() and not run.modes_up_to_date()
    modes = run.modes
    assert list(modes.columns) == mode_columns()
    np.testing.assert_array_equal(modes["step"], run.steps)
    pd.testing.assert_frame_equal(modes, pd.read_csv(copy / "modes.csv"))
    stamp = (copy / "modes.csv").stat().st_mtime_ns
    assert run.modes_up_to_date()
    run.modes
    assert (copy / "modes.csv").stat().st_mtime_ns == stamp  # read, not computed again
    later = stamp + 10**9
    os.utime(copy / "trajectory.dcd", ns=(later, later))
    assert not run.modes_up_to_date()
    pd.testing.assert_frame_equal(run.modes, modes)  # the same trajectory gives the same modes
    assert (copy / "modes.csv").stat().st_mtime_ns != stamp


def test_plots_draw_on_the_ax_given_and_return_it(folder):
    run = open_run(folder)
    fig = new_figure()
    ax = fig.subplots()
    assert run.plot_report("F_wall", ax=ax) is ax
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), run.report["L_over_L0"])
    np.testing.assert_array_equal(line.get_ydata(), run.report["F_wall"])
    assert ax.get_xlim()[0] > ax.get_xlim()[1]  # compression left to right
    with pytest.raises(KeyError, match="no column"):
        run.plot_report("nope", ax=ax)

    ax2 = new_figure().subplots()
    assert run.plot_unrolled(-1, ax=ax2) is ax2
    (mesh,) = [c for c in ax2.collections if isinstance(c, matplotlib.collections.TriMesh)]
    x = run.positions(-1)
    np.testing.assert_allclose(mesh.get_array(), np.hypot(x[:, 0], x[:, 1]) - run.scene.shell.R0, atol=1e-12)

    ax3 = new_figure().add_subplot(projection="3d")
    assert run.plot_shell(0, ax=ax3) is ax3 and len(ax3.collections) == 1
    assert run.plot_report().figure is not fig  # without an ax: a figure of its own


def test_not_a_run_folder(tmp_path):
    with pytest.raises(RunFolderError, match="no scene.toml"):
        open_run(tmp_path)
