"""The study's parameters in one place: the scene files of the study (systems/exp*.toml) and its
sweep files (systems/sweeps/{modemap_thin,modemap_thick,hardness}.toml) hold the full size of
omm_coreshell.study.tables, key for key.

The files are hand-written (their comments say why each value is what it is) and checked here
rather than generated: a generator would have to carry those comments, and the output intervals
(how often a run writes, not what it computes) are round numbers in the files where the tables
compute them from a spacing in L/L0; here they are checked as spacings.
"""

import re
from pathlib import Path

import pytest

from omm_coreshell.model.scene import load_scene, scene_from_dict, scene_to_dict
from omm_coreshell.study import scaling, tables
from omm_coreshell.sweep.spec import load_sweep

SYSTEMS = Path(__file__).resolve().parents[2] / "systems"
#: Each scene file of the study and the full-size point of the tables that it is.
SCENES = {
    "exp1_modemap_thin.toml": ("modemap_thin", "gap = 1"),
    "exp1_modemap_thick.toml": ("modemap_thick", "gap = 1"),
    "exp1_hardness.toml": ("hardness", "ks = 200000"),
    "exp2_response_thin.toml": ("response_thin", "thin"),
    "exp2_response_thick.toml": ("response_thick", "thick"),
    "exp3_force.toml": ("force_curves", "base"),
    "exp3_force_plastic.toml": ("force_plastic", "softening"),
}
#: Each sweep file of the study and the experiment whose full-size points it holds, in order.
SWEEPS = {name + ".toml": name for name in ("modemap_thin", "modemap_thick", "hardness")}
#: How often a run writes: not what it computes.
OUTPUT = ("report_interval", "trajectory_interval", "checkpoint_interval")


def _computed(scene) -> dict:
    """The scene's tables, every default filled in, without the output intervals."""
    d = scene_to_dict(scene)
    for key in OUTPUT:
        d["run"].pop(key, None)
    return d


def _full(name):
    return {p.label: scene_from_dict(p.tables) for p in scaling.points(name, "full")}


def test_every_study_scene_file_is_a_point_of_the_tables():
    assert sorted(p.name for p in SYSTEMS.glob("exp*.toml")) == sorted(SCENES)


@pytest.mark.parametrize("file", sorted(SCENES))
def test_scene_file_is_its_full_size_point(file):
    name, label = SCENES[file]
    scene, want = load_scene(SYSTEMS / file), _full(name)[label]
    assert _computed(scene) == _computed(want)
    # the comment's size and cost are the scene's
    said = re.search(r"about ([\d,]+) beads and ([\d.e+]+) steps", (SYSTEMS / file).read_text())
    beads, steps = said.groups()
    assert int(beads.replace(",", "")) == scene.shell.n_beads
    assert float(steps) == pytest.approx(scene.n_steps, rel=0.005)


@pytest.mark.parametrize("file", sorted(SWEEPS))
def test_sweep_file_is_its_full_size(file):
    name = SWEEPS[file]
    sweep = load_sweep(SYSTEMS / "sweeps" / file)
    got = [p.scene for p in sweep.points]
    want = list(_full(name).values())
    assert [_computed(s) for s in got] == [_computed(s) for s in want]
    # the output intervals: the full size's spacings in L/L0, within the rounding of the file's numbers
    s = tables.SAMPLING["full"]
    for scene in got:
        per_step = abs(scene.walls.v) * scene.dynamics.dt / scene.shell.length  # L/L0 per step
        assert scene.run.report_interval * per_step == pytest.approx(s["report_dx"], rel=0.01)
        assert scene.run.trajectory_interval * per_step == pytest.approx(s["frame_dx"], rel=0.01)
