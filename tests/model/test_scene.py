"""Scene validation: every bad input gets a clear error naming the key; resolved scenes round-trip."""

import math
from pathlib import Path

import pytest

from omm_coreshell import SceneError, dump_scene, load_scene, replace, scene_from_dict

SYSTEMS = sorted(Path(__file__).resolve().parents[2].joinpath("systems").glob("*.toml"))
GOOD = {
    "shell": {"R0": 10.0, "L0": 100.0, "t": 0.23},
    "core": {"R_in": 9.0},
    "walls": {"v": -1e-4, "target": 0.5},
}


def bad(**changes):
    d = {k: dict(v) for k, v in GOOD.items()}
    for key, value in changes.items():
        section, name = key.split("__")
        if value is KeyError:
            d[section].pop(name)
        else:
            d.setdefault(section, {})[name] = value
    return d


@pytest.mark.parametrize(
    "changes, key, words",
    [
        ({"shell__R_0": 1.0}, "shell.R_0", "unknown key"),
        ({"shell__R0": "ten"}, "shell.R0", "expected a number"),
        ({"shell__R0": -1.0}, "shell.R0", "positive"),
        ({"shell__R0": 0.5}, "shell.R0", "fewer than 6 beads"),
        ({"shell__L0": 2.0}, "shell.L0", "at least 4 rings"),
        ({"shell__t": 0.0}, "shell.t", "positive"),
        ({"shell__t": -0.2}, "shell.t", "positive"),
        ({"shell__kb": 1000.0}, "shell.t, shell.kb", "never both"),
        ({"shell__ks": 0.0}, "shell.ks", "positive"),
        ({"shell__plasticity": "hard"}, "shell.plasticity", "must be one of"),
        ({"shell__rest_angles": "flat"}, "shell.rest_angles", "must be one of"),
        ({"shell__excluded_volume": 1}, "shell.excluded_volume", "true or false"),
        ({"shell__yield_angle": 200.0}, "shell.yield_angle", "(0, 180)"),
        ({"core__R_in": 10.0}, "core.R_in", "smaller than shell.R0"),
        ({"core__R_in": 12.0}, "core.R_in", "smaller than shell.R0"),
        ({"core__R_in": 9.6}, "core.R_in", "starts in contact"),
        ({"core__R_in": KeyError}, "core.R_in", "required key is missing"),
        ({"walls__target": 1.2}, "walls.target", "below L/L0 = 1"),
        ({"walls__target": 0.0}, "walls.target", "positive"),
        ({"walls__update_interval": 0}, "walls.update_interval", ">= 1"),
        ({"walls__update_interval": 2.5}, "walls.update_interval", "expected an integer"),
        ({"walls__ends": "glued"}, "walls.ends", "must be one of"),
        ({"dynamics__dt": 0.0}, "dynamics.dt", "positive"),
        ({"dynamics__temperature": -1.0}, "dynamics.temperature", ">= 0"),
        ({"dynamics__seed": True}, "dynamics.seed", "expected an integer"),
        ({"run__platform": "GPU"}, "run.platform", "must be one of"),
        ({"run__report_interval": 0}, "run.report_interval", ">= 1"),
        ({"run__precision": "single"}, "run.precision", "no precision setting"),
        ({"run__threads": 2, "run__platform": "Reference"}, "run.threads", "CPU platform only"),
    ],
)
def test_bad_value_names_key(changes, key, words):
    with pytest.raises(SceneError) as err:
        scene_from_dict(bad(**changes))
    assert str(err.value).startswith(key + ":"), str(err.value)
    assert words in str(err.value)


def test_unknown_table_and_missing_shell():
    with pytest.raises(SceneError, match="unknown table"):
        scene_from_dict({**GOOD, "cores": {"R_in": 9.0}})
    with pytest.raises(SceneError, match="shell: the \\[shell\\] table is required"):
        scene_from_dict({"core": {"R_in": 9.0}})
    # every shipped sweep file given where a scene goes is named for what it is
    sweeps = Path(__file__).resolve().parents[2] / "systems" / "sweeps"
    for path in sorted(sweeps.glob("*.toml")):
        with pytest.raises(SceneError, match="a sweep file .* omm-coreshell sweep FILE"):
            load_scene(path)


def test_static_scene_needs_steps():
    with pytest.raises(SceneError, match="run.steps"):
        scene_from_dict({"shell": {"R0": 10.0, "L0": 20.0}})
    assert scene_from_dict({"shell": {"R0": 10.0, "L0": 20.0}, "run": {"steps": 10}}).n_steps == 10


def test_derived_quantities():
    s = scene_from_dict(GOOD)
    assert s.shell.bending_stiffness == pytest.approx(3 * 0.23**2 * 2e5 / 32)  # kb near 1e3 at t = 0.23
    assert s.shell.n_per_ring == round(2 * math.pi * 10)
    assert s.shell.length == pytest.approx((s.shell.n_rings - 1) * math.sqrt(3) / 2)
    assert abs(s.shell.length - 100.0) <= math.sqrt(3) / 4
    # steps to the target: L0 + v t = target L0
    assert s.n_steps * 1e-4 * 5e-4 == pytest.approx(0.5 * s.shell.length, abs=1e-4 * 5e-4)
    t = replace(s, **{"shell.kb": s.shell.bending_stiffness})
    assert t.shell.t is None and t.shell.thickness == pytest.approx(0.23)


def test_resolved_scene_round_trips(tmp_path):
    s = scene_from_dict(GOOD)
    text = dump_scene(s)
    assert "kb = " in text and "[derived]" in text and "R_in = 9.0" in text
    path = tmp_path / "scene.toml"
    path.write_text(text)
    assert load_scene(path) == s


def test_edited_derived_table_is_refused(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(dump_scene(scene_from_dict(GOOD)).replace("n_beads = ", "n_beads = 1"))
    with pytest.raises(SceneError, match="derived.n_beads"):
        load_scene(path)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nope.toml")
    p = tmp_path / "broken.toml"
    p.write_text("[shell\nR0 = 1")
    with pytest.raises(SceneError, match="broken.toml: not valid TOML"):
        load_scene(p)


@pytest.mark.parametrize("path", SYSTEMS, ids=[p.name for p in SYSTEMS])
def test_shipped_scenes_load(path):
    scene = load_scene(path)
    assert scene.n_steps > 0


def test_docs_list_every_key_as_the_code_has_it():
    from omm_coreshell.model.scene import reference_markdown

    docs = Path(__file__).resolve().parents[2] / "docs" / "scenes.md"
    assert docs.read_text() == reference_markdown(), (
        "regenerate: python -m omm_coreshell.model.scene > docs/scenes.md"
    )
