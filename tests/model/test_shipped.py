"""The shipped scenes: listed, found by name from any folder, copied out; a path works as before."""

from pathlib import Path

import pytest

from omm_coreshell import SceneError, load_scene, read_status
from omm_coreshell.cli.main import main, parse_args
from omm_coreshell.model.shipped import (
    copy_scene,
    find_scene,
    scene_summary,
    shipped_folder,
    shipped_scenes,
    shipped_sweeps,
)
from omm_coreshell.sweep.spec import SweepError, load_sweep

SYSTEMS = Path(__file__).resolve().parents[2] / "systems"


def test_every_scene_of_systems_is_shipped_by_its_stem():
    shipped = shipped_scenes()
    assert list(shipped) == sorted(p.stem for p in SYSTEMS.glob("*.toml"))
    for name, path in shipped.items():
        assert path.read_bytes() == (SYSTEMS / f"{name}.toml").read_bytes(), name
    assert (shipped_folder() / "sweeps" / "tiny.toml").is_file()


def test_the_install_carries_a_copy_of_the_scenes():
    """The wheel and the editable install put systems/ into the package (CMakeLists.txt); in a source
    tree the tree's own folder is read, but the installed copy is there too (reinstall after adding a
    scene: pip install -e .)."""
    import omm_coreshell

    copies = [Path(p) / "systems" for p in omm_coreshell.__path__ if (Path(p) / "systems").is_dir()]
    assert copies, f"no systems/ in {omm_coreshell.__path__}: reinstall (pip install -e .)"
    assert sorted(p.stem for p in copies[0].glob("*.toml")) == sorted(shipped_scenes())


def test_a_name_loads_the_shipped_scene_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    expected = load_scene(SYSTEMS / "demo.toml")
    assert load_scene("demo") == expected
    assert load_scene("demo.toml") == expected
    assert find_scene("demo") == shipped_scenes()["demo"]


def test_a_path_is_read_as_ever_even_where_a_name_matches(tmp_path, monkeypatch):
    """A file in the current folder wins over the shipped scene of the same name."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "demo").write_text("[shell]\nR0 = 4.0\nL0 = 8.0\n[walls]\nv = -0.01\ntarget = 0.9\n")
    assert find_scene("demo") == Path("demo")
    assert load_scene("demo").shell.R0 == 4.0
    with pytest.raises(SceneError, match=r"nowhere/demo.toml: no such scene file$"):
        load_scene(Path("nowhere") / "demo.toml")


def test_an_unknown_name_lists_the_shipped_scenes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SceneError, match="no shipped scene of that name; shipped: demo, ") as info:
        load_scene("demo_typo")
    assert "release_demo" in str(info.value)


def test_copy_writes_the_scene_out_and_keeps_an_edit(tmp_path):
    target = copy_scene("demo", tmp_path)
    assert target == tmp_path / "demo.toml"
    assert target.read_bytes() == (SYSTEMS / "demo.toml").read_bytes()
    target.write_text(target.read_text() + "\n# edited\n")
    with pytest.raises(FileExistsError, match="demo.toml exists"):
        copy_scene("demo", tmp_path)
    assert target.read_text().endswith("# edited\n")
    assert copy_scene("demo.toml", target, overwrite=True) == target
    assert target.read_bytes() == (SYSTEMS / "demo.toml").read_bytes()
    assert (
        copy_scene("release_demo", tmp_path / "mine.toml").read_bytes()
        == (SYSTEMS / "release_demo.toml").read_bytes()
    )
    with pytest.raises(FileNotFoundError, match="no shipped scene 'nope'"):
        copy_scene("nope", tmp_path)


def test_summary_is_the_first_sentence_of_the_leading_comment(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("# A shell. More words\n# on a second line.\n[shell]\n# not this\n")
    assert scene_summary(f) == "A shell."
    f.write_text("# No full stop here\n# and here\n\n[shell]\n")
    assert scene_summary(f) == "No full stop here and here"
    f.write_text("[shell]\n")
    assert scene_summary(f) == ""


def test_cli_lists_one_line_per_scene_with_its_beads(capsys):
    assert main(parse_args(["scenes"])) == 0
    lines = capsys.readouterr().out.splitlines()
    shipped = shipped_scenes()
    listed = lines[: len(shipped)]
    assert [line.split()[0] for line in listed] == list(shipped)
    for line, path in zip(listed, shipped.values()):
        assert f"{load_scene(path).shell.n_beads:,} beads" in line
        assert line.endswith(scene_summary(path))
    assert "omm-coreshell run NAME" in lines[len(shipped) + 1]
    # then the shipped sweep files, one line each with their number of points
    sweeps = shipped_sweeps()
    assert list(sweeps) == sorted(p.stem for p in (SYSTEMS / "sweeps").glob("*.toml"))
    listed = lines[lines.index("sweeps:") + 1 :][: len(sweeps)]
    for line, (name, path) in zip(listed, sweeps.items()):
        assert line.split()[:3] == [name, str(len(load_sweep(path).points)), "points"]
    assert lines[-1] == "run one: omm-coreshell sweep NAME --out DIR"


def test_a_sweep_by_name_is_the_shipped_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    by_name, by_path = load_sweep("tiny"), load_sweep(SYSTEMS / "sweeps" / "tiny.toml")
    assert [p.name for p in by_name.points] == [p.name for p in by_path.points]
    assert by_name.text == by_path.text
    shipped = ", ".join(sorted(p.stem for p in (SYSTEMS / "sweeps").glob("*.toml")))
    with pytest.raises(SweepError, match=f"no shipped sweep of that name; shipped: {shipped} "):
        load_sweep("tiny_typo")
    with pytest.raises(SweepError, match="no such sweep file"):
        load_sweep(Path("nowhere") / "tiny.toml")


def test_cli_copy_and_its_refusals(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(parse_args(["scenes", "copy", "demo"])) == 0
    assert (tmp_path / "demo.toml").read_bytes() == (SYSTEMS / "demo.toml").read_bytes()
    assert main(parse_args(["scenes", "copy", "demo"])) == 2
    assert "exists" in capsys.readouterr().err
    assert main(parse_args(["scenes", "copy", "demo", "--overwrite"])) == 0
    assert main(parse_args(["scenes", "copy"])) == 2
    assert main(parse_args(["scenes", "copy", "nope"])) == 2
    assert "no shipped scene 'nope'" in capsys.readouterr().err


def test_cli_runs_a_shipped_scene_by_name_from_another_folder(tmp_path, monkeypatch):
    """``omm-coreshell run demo --out D`` in a folder with no scene files: the shipped demo, whose
    scene.toml in the run folder is the shipped scene."""
    monkeypatch.chdir(tmp_path)
    assert main(parse_args(["run", "demo", "--out", "D", "--steps", "20", "--quiet"])) == 0
    assert load_scene(tmp_path / "D" / "scene.toml") == load_scene(SYSTEMS / "demo.toml")
    assert read_status(tmp_path / "D")["step"] == 20
