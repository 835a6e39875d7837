"""One real compression, analyzed end to end.

The scene: the shared short compression (tests/shells.py THIN, the ``thin_compression`` fixture,
analyzed here in a copy): a thin shell (t = 0.23, R0 = 4, L0 = 20, 600 beads) with a 1-sigma gap
to its core, compressed at v = -0.2 (2000 times the study's rate) to L/L0 = 0.94: 12,000 steps.
What it does (seen in its pictures): it shortens as a plain cylinder, buckles at L/L0 ~ 0.955
(the wall force drops) into rings of diamonds, inward facets on the core and outward ridges
between them.  So the test expects: smooth frames, then diamond frames, the change at the force drop;
no sagging, spiral or groove (a thin shell over a close core, docs/model.md) and
checks each classification against the frame's own geometry with plain numpy.
"""

import shutil

import numpy as np
import pandas as pd
import pytest

from omm_coreshell import build_system
from omm_coreshell.analysis.modes import detect_modes
from omm_coreshell.analysis.pipeline import analyze_run, iter_frames, mode_columns
from omm_coreshell.analysis.shape import lattice_coordinates


@pytest.fixture(scope="module")
def run(thin_compression, tmp_path_factory):
    folder, scene = thin_compression
    out = shutil.copytree(folder, tmp_path_factory.mktemp("analyze") / "run")
    modes = analyze_run(out)
    return out, scene, modes


def test_files_and_columns(run):
    out, scene, modes = run
    assert list(modes.columns) == mode_columns()
    on_disk = pd.read_csv(out / "modes.csv")
    assert list(on_disk.columns) == mode_columns() and len(on_disk) == len(modes)
    n_frames = scene.n_steps // scene.run.trajectory_interval
    every = scene.run.trajectory_interval
    assert modes["step"].tolist() == [every * (k + 1) for k in range(n_frames)]
    tr = pd.read_csv(out / "transitions.csv")
    assert list(tr.columns)[:4] == ["L_over_L0", "kind", "before", "after"]
    assert (out / "response.png").stat().st_size > 10_000
    # the first and last frames and the frame where the modes change, at least
    assert len(list((out / "pictures").glob("shell_*.png"))) >= 3


def test_smooth_then_diamond_at_the_force_drop(run):
    out, scene, modes = run
    labels = modes["modes"].tolist()
    assert labels[0] == "smooth"
    assert set(labels) <= {"smooth", "diamond", "diamond;wrinkle"}
    first = labels.index(next(lb for lb in labels if "diamond" in lb))
    assert all(lb == "smooth" for lb in labels[:first])
    assert all("diamond" in lb for lb in labels[first:])
    assert 0.93 < modes["L_over_L0"].iloc[first] < 0.98
    tr = pd.read_csv(out / "transitions.csv")
    jump = tr[tr["kind"] == "jump_F"]
    assert len(jump) >= 1 and float(jump["after"].iloc[0]) < float(jump["before"].iloc[0])  # the force drops
    dx = abs(scene.walls.v) * scene.dynamics.dt * scene.run.trajectory_interval / scene.shell.length
    assert abs(jump["L_over_L0"].iloc[0] - modes["L_over_L0"].iloc[first]) <= 1.01 * dx
    change = tr[tr["kind"] == "modes"]
    assert change["before"].iloc[0] == "smooth" and "diamond" in change["after"].iloc[0]
    assert (modes["n_sagging"] == 0).all()


def test_classification_matches_the_geometry_of_the_frames(run):
    out, scene, modes = run
    built = build_system(scene)
    lat, R0 = built.lattice, scene.shell.R0
    labels = dict(zip(modes["step"], modes["modes"]))
    for k, step, x in iter_frames(out):
        sh = lattice_coordinates(x, lat)
        rbar = sh.r.mean(axis=1)
        res = sh.r - rbar[:, None]
        assert np.all(np.diff(sh.z.mean(axis=1)) > 0)  # no fold anywhere
        if labels[step] == "smooth":  # a cylinder: no bead off it by half the depth of a facet
            assert np.abs(res).max() < 0.15 and np.ptp(rbar) < 0.06
        else:  # facets in, ridges out, not axisymmetric
            assert sh.r.min() < R0 - 0.25 and sh.r.max() > R0 + 0.1
            assert res.std() > 2 * rbar.std()


def test_mirror_image_is_the_same_mode(run):
    # a diamond lattice is achiral: relabel the beads of the mirrored frame (y -> -y, so the bead
    # at column u takes the place of column -u) and the classification is the same
    out, scene, modes = run
    built = build_system(scene)
    lat = built.lattice
    *_, (_, step, x) = list(iter_frames(out))
    mirror = x * np.array([1.0, -1.0, 1.0])
    relabel = lat.index(lat.ring, -lat.column)
    fm = detect_modes(x, lat, scene.shell.R0, scene.core.R_in)
    fm_mirror = detect_modes(mirror[relabel], lat, scene.shell.R0, scene.core.R_in)
    assert "diamond" in fm.modes and fm_mirror.modes == fm.modes


def test_region_energies_agree_with_the_report(run):
    # the whole-shell E_b/E_s from per-bead energies of the (float32) frames equals report.csv's
    out, scene, modes = run
    report = pd.read_csv(out / "report.csv").set_index("step")
    both = modes.set_index("step").join(report[["E_bend", "E_stretch"]], how="inner")
    assert len(both) == len(modes)
    expected = both["E_bend"] / both["E_stretch"]
    assert np.allclose(both["Eb_Es"], expected, rtol=2e-3)
    d = modes.dropna(subset=["diamond_Eb_Es"])
    assert len(d) and np.all(d["diamond_Eb_Es"] > 0)


def test_every_other_frame(run):
    out, scene, modes = run
    half = analyze_run(out, every=2, pictures=False)
    full = modes.iloc[::2].reset_index(drop=True)
    assert half["step"].tolist() == full["step"].tolist()
    assert half["modes"].tolist() == full["modes"].tolist()


def test_cli_analyze_and_movie(run, tmp_path):
    from omm_coreshell.cli.main import main, parse_args

    out, scene, modes = run
    assert main(parse_args(["analyze", str(out), "--every", "3", "--no-pictures", "--quiet"])) == 0
    assert len(pd.read_csv(out / "modes.csv")) == len(modes[::3])
    assert main(parse_args(["analyze", str(tmp_path), "--quiet"])) == 2  # not a run folder
    gif = tmp_path / "c.gif"
    assert (
        main(
            parse_args(
                [
                    "movie",
                    str(out),
                    "--format",
                    "gif",
                    "--every",
                    "10",
                    "--out",
                    str(gif),
                    "--no-modes",
                    "--quiet",
                ]
            )
        )
        == 0
    )
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == len(range(0, len(modes), 10))
    analyze_run(out, pictures=False)  # leave the full analysis in place for the other tests
