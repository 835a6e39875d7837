"""omm_coreshell.study (omm-coreshell reproduce): every experiment end to end at the
tiny size, its tables checked against the run folders they come from, and the scaled and full
scenes checked against the study's parameters.

The tiny runs share one sweep folder and one Dask worker (module fixtures), as the script's
``all`` does, so a scene two experiments need runs once; the whole module takes about a minute
on 2 cores.
"""

import json
import math

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from omm_coreshell.cli import reproduce as cli_reproduce
from omm_coreshell.cli.main import main as _main
from omm_coreshell.cli.main import parse_args
from omm_coreshell.model.scene import load_scene, scene_from_dict, scene_to_dict
from omm_coreshell.model.schema import GAP
from omm_coreshell.study import experiments, scaling, tables

#: End to end, every experiment at the tiny size (about a minute on 2 cores): CI runs these with --runslow.
end_to_end = pytest.mark.slow

# ---------------------------------------------------------------------------------------------
# The sizes as data: full = the study (docs/model.md), scaled = what fits here


def _scenes(name, size):
    return [scene_from_dict(p.tables) for p in scaling.points(name, size)]


def test_one_table_of_experiments():
    """Every experiment of the tables has an entry in the table of experiments, and no other."""
    assert set(experiments.EXPERIMENTS) == set(tables.TABLE)
    assert experiments.ORDER == tuple(experiments.EXPERIMENTS)


def test_full_size_is_the_study():
    """Every full-size scene validates and carries the study's parameters (docs/model.md)."""
    for name in experiments.ORDER:
        for p, s in zip(scaling.points(name, "full"), _scenes(name, "full")):
            assert s.walls.v == -1e-4 or p.label.startswith("v:")
            assert s.shell.ks in (5e4, 1e5, 2e5, 4e5, 8e5)
            assert s.shell.n_beads == round(2 * math.pi * s.shell.R0) * (
                round(s.shell.L0 / (math.sqrt(3) / 2)) + 1
            )
    for name, t in (("modemap_thin", 0.23), ("modemap_thick", 2.3)):
        sc = _scenes(name, "full")
        assert [round(s.gap, 9) for s in sc] == list(map(float, range(1, 11)))
        assert all((s.shell.R0, s.shell.L0, s.shell.t, s.walls.target) == (20.0, 200.0, t, 0.5) for s in sc)
    hard = _scenes("hardness", "full")
    assert all((s.shell.R0, s.core.R_in, s.shell.t) == (20.0, 16.0, 0.23) for s in hard)
    assert len({s.shell.ks for s in hard}) == len(hard) >= 3
    # a stiffer lattice vibrates faster: the time step shrinks as 1/sqrt(ks) above 2e5
    for s in hard:
        assert s.dynamics.dt == pytest.approx(5e-4 * min(1.0, math.sqrt(2e5 / s.shell.ks)))
    (thin,) = _scenes("response_thin", "full")
    assert (thin.shell.R0, thin.core.R_in, thin.shell.L0, thin.shell.t) == (10.0, 9.0, 200.0, 0.23)
    (thick,) = _scenes("response_thick", "full")
    assert (thick.shell.R0, thick.core.R_in, thick.shell.L0, thick.shell.t) == (20.0, 18.0, 300.0, 2.3)
    plastic = _scenes("force_plastic", "full")
    assert {s.shell.plasticity for s in plastic} == {"softening", "none"}
    assert all((s.shell.R0, s.shell.L0) == (20.0, 300.0) for s in plastic)
    force = scaling.points("force_curves", "full")
    varied = {p.label.split(":")[0] for p in force} - {"base"}
    assert varied == {"L0", "R_in", "v", "t"}
    assert all(s.shell.R0 == 20.0 for s in _scenes("force_curves", "full"))


def test_each_variation_changes_one_thing():
    """A force-curve variation differs from its base scene only in its variable (and the
    intervals and time step that follow from it)."""
    key = {
        "L0": [("shell", "L0")],
        "R_in": [("core", "R_in")],
        "v": [("walls", "v")],
        "t": [("shell", "t"), ("dynamics", "dt"), ("walls", "target")],
    }
    for size in tables.SIZES:
        specs = scaling.points("force_curves", size)
        base = scene_to_dict(scene_from_dict(specs[0].tables))
        for p in specs[1:]:
            d = scene_to_dict(scene_from_dict(p.tables))
            diff = {(sec, k) for sec in d for k in d[sec] if d[sec][k] != base[sec].get(k)}
            diff -= {
                ("run", "report_interval"),
                ("run", "trajectory_interval"),
                ("run", "checkpoint_interval"),
            }
            allowed = set(key[p.label.split(":")[0]])
            assert diff and diff <= allowed, (size, p.label, diff)


def test_scaled_keeps_what_selects_the_modes():
    """Thick shells keep R0 = 20 (shrunk, they buckle into an oval); every scaled experiment
    fits in about an hour on 2 cores (<= 4e9 bead-steps at ~1e6 bead-steps/s), and every full
    one is at least 1e4 times costlier."""
    for name in ("modemap_thick", "response_thick"):
        assert all(s.shell.R0 == 20.0 and s.shell.t == 2.3 for s in _scenes(name, "scaled"))
    for name in experiments.ORDER:
        scaled = scaling.cost(scaling.points(name, "scaled"))["bead_steps"]
        assert scaled <= 4e9, name
        assert scaling.cost(scaling.points(name, "full"))["bead_steps"] >= 1e4 * scaled, name


def test_similar_keeps_the_dimensionless_groups_of_full():
    """--size similar: every point has the full size's R0/t, gap/t, L0/R0 and R0^3/(L0^2 t) (docs/model.md,
    "Proportions"), one factor per experiment (0.5 for the thick shells by default, raised for the
    thin ones so the shortest buckling wavelength stays at 5 a0), the similar rate and depth."""
    for name in experiments.ORDER:
        full = {p.label: scene_from_dict(p.tables) for p in scaling.points(name, "full")}
        for label, like, _ in tables.SIMILAR_EXTRA.get(name, ()):
            full[label] = full[like]  # an added point: a full-size point with more changes
        sim = scaling.points(name, "similar")
        assert sim and {p.label for p in sim} <= set(full)
        f = scaling.similar_factor(name)
        for p in sim:
            s, g = scene_from_dict(p.tables), full[p.label]
            got, want = scaling.groups(s), scaling.groups(g)
            for k in ("R0/t", "gap/t", "L0/R0", "R0^3/(L0^2 t)"):
                assert got[k] == pytest.approx(want[k], rel=1e-12), (name, p.label, k)
            assert s.shell.R0 == pytest.approx(f * g.shell.R0) and s.shell.L0 == pytest.approx(f * g.shell.L0)
            # the lattice still resolves the shortest buckling wavelength (hand formula, nu = 1/3)
            lam = 2 * math.pi * math.sqrt(s.shell.R0 * s.shell.t) / (12 * (8 / 9)) ** 0.25
            assert got["lambda/a0"] == pytest.approx(lam) and lam >= tables.SIMILAR["lambda_min"] - 1e-9
            assert s.walls.v == pytest.approx(tables.SIMILAR["v"] * g.walls.v / tables.STUDY["walls"]["v"])
            assert s.walls.target >= tables.SIMILAR["target"]
            assert s.dynamics.dt == pytest.approx(g.dynamics.dt)  # 5e-4 (the thin shells' 1e-3 blew up)
    (thick,) = _scenes("response_thick", "similar")
    assert (thick.shell.R0, thick.shell.t, thick.core.R_in, thick.shell.L0) == pytest.approx(
        (10, 1.15, 9, 150)
    )
    # the lattice's count by hand: round(2 pi R0) beads per ring, round(L0 / (sqrt(3)/2)) + 1 rings
    assert thick.shell.n_beads == round(2 * math.pi * 10) * (round(150 / (math.sqrt(3) / 2)) + 1)
    # the thin response shell cannot shrink to half: its shortest wavelength is 5.3 a0 at full size
    (full_thin,) = _scenes("response_thin", "full")
    lam = 2 * math.pi * math.sqrt(full_thin.shell.R0 * full_thin.shell.t) / (12 * (8 / 9)) ** 0.25
    assert lam == pytest.approx(5.27, abs=0.01)
    assert scaling.similar_factor("response_thin") == pytest.approx(tables.SIMILAR["lambda_min"] / lam)
    assert scaling.similar_factor("response_thick", 0.3) == pytest.approx(0.3)
    # the mode maps keep the gaps where the study's trend changes, shrunk by the factor
    f = scaling.similar_factor("modemap_thick")
    assert [s.gap for s in _scenes("modemap_thick", "similar")] == pytest.approx([f * g for g in (2, 5, 10)])
    # the plastic force curve: the elastic shell and the three readings of the study's plasticity
    plastic = {s.shell.plasticity for s in _scenes("force_plastic", "similar")}
    assert plastic == {"none", "softening", "torque_halved", "permanent_set"}
    with pytest.raises(ValueError):
        scaling.similar_factor("response_thick", 1.5)


def test_intervals_follow_the_spacing():
    """Report and frame intervals give the size's spacing in L/L0 whatever L0, v and dt."""
    for changes in ({}, {"shell.L0": 50.0, "walls.v": -0.05, "dynamics.dt": 1e-3}):
        t = scaling.scene_tables(changes)
        iv = scaling.intervals(t, "scaled")
        s = scene_from_dict(t)
        per_step = abs(s.walls.v) * s.dynamics.dt / s.shell.length
        assert iv["run.report_interval"] * per_step == pytest.approx(
            tables.SAMPLING["scaled"]["report_dx"], rel=0.01
        )
        assert iv["run.trajectory_interval"] % iv["run.report_interval"] == 0
        assert iv["run.trajectory_interval"] * per_step == pytest.approx(
            tables.SAMPLING["scaled"]["frame_dx"], rel=0.2
        )


# ---------------------------------------------------------------------------------------------
# Every experiment end to end at the tiny size


@pytest.fixture(scope="module")
def client():
    with experiments.local_client() as c:
        yield c


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("reproduce")


def _run(name, out, client):
    res = experiments.run_experiment(
        name, "tiny", out, client=client, publish=out / "published", log=lambda *a: None
    )
    png = out / name / f"{name}.png"
    img = mpimg.imread(png)
    assert img.shape[0] > 200 and img.shape[1] > 300 and img[..., :3].std() > 0.01  # a drawn figure
    assert (out / "published" / png.name).exists()
    index = json.loads((out / name / "points.json").read_text())
    assert [p["label"] for p in index] == [lab for lab, _ in tables.TABLE[name]["tiny"]["points"]]
    return res, {p["label"]: out / "runs" / p["point"] for p in index}


@pytest.mark.parametrize("name", ["modemap_thin", "modemap_thick", "hardness"])
@end_to_end
def test_mode_maps(name, out, client):
    res, folders = _run(name, out, client)
    table = pd.read_csv(out / name / f"{name}.csv")
    summary = pd.read_csv(out / name / "points" / "summary.csv")
    y = "ks" if name == "hardness" else "gap"
    want = {
        lab: (dict(ch)[GAP] if y == "gap" else dict(ch)["shell.ks"])
        for lab, ch in tables.TABLE[name]["tiny"]["points"]
    }
    for label, folder in folders.items():
        # the map's band sits at the point's own gap (or ks), read back from its scene.toml
        values = summary.loc[summary["point"] == folder.name, y].unique()
        assert values == pytest.approx([want[label]])
        sc = load_scene(folder / "scene.toml")
        assert (sc.gap if y == "gap" else sc.shell.ks) == pytest.approx(want[label])
        # the table's onsets, against a plain loop over the point's modes.csv
        modes = pd.read_csv(folder / "modes.csv")
        first = {}
        for x, lab in zip(modes["L_over_L0"], modes["modes"].fillna("")):
            for m in filter(None, lab.split(";")):
                first.setdefault(m, x)
        mine = table[table["label"] == label]
        assert dict(zip(mine["mode"], mine["L_first"])) == pytest.approx(first)


@pytest.mark.parametrize("name", ["response_thin", "response_thick"])
@end_to_end
def test_responses(name, out, client):
    res, folders = _run(name, out, client)
    (folder,) = folders.values()
    report = pd.read_csv(folder / "report.csv")
    tr = pd.read_csv(out / name / f"{name}_transitions.csv")
    assert len(tr) == len(pd.read_csv(folder / "transitions.csv"))
    order = np.argsort(report["L_over_L0"].to_numpy())
    for _, row in tr.iterrows():
        F = np.interp(
            row["L_over_L0"], report["L_over_L0"].to_numpy()[order], report["F_wall"].to_numpy()[order]
        )
        assert row["F"] == pytest.approx(F, rel=1e-8)
    onsets = pd.read_csv(out / name / f"{name}_modes.csv")
    assert onsets["mode"].iloc[0] == "smooth"  # every compression starts undeformed
    assert (np.diff(onsets["L_first"].to_numpy()) <= 0).all()


@pytest.mark.parametrize("name", ["force_curves", "force_plastic"])
@end_to_end
def test_force_curves(name, out, client):
    res, folders = _run(name, out, client)
    table = pd.read_csv(out / name / f"{name}.csv").set_index("label")
    for label, folder in folders.items():
        report = pd.read_csv(folder / "report.csv")
        sc = load_scene(folder / "scene.toml")
        row = table.loc[label]
        assert row["F_max"] == pytest.approx(report["F_wall"].max())
        assert row["L0"] == pytest.approx(sc.shell.length) and row["plasticity"] == sc.shell.plasticity
        # before buckling the shell is a uniformly compressed cylinder: its modulus is the lattice's
        # Y = Y2D / t = 2 ks / (sqrt(3) t) (docs/model.md), within 10% at this size and rate
        assert row["Y_initial"] == pytest.approx(
            2 * sc.shell.ks / (math.sqrt(3) * sc.shell.thickness), rel=0.1
        )
    if name == "force_plastic":
        assert set(table["plasticity"]) == {"softening", "none"}


@pytest.mark.parametrize("name", ["release_elastic", "release_plastic"])
@end_to_end
def test_releases(name, out, client):
    res, folders = _run(name, out, client)
    (at,) = tables.TABLE[name]["tiny"]["release"]["at"]
    table = pd.read_csv(out / name / f"{name}.csv")
    for label, folder in folders.items():
        rel = out / name / f"release_{folder.name}_at{at:g}"
        report = pd.read_csv(rel / "report.csv")
        sc = load_scene(folder / "scene.toml")
        frame_dx = sc.run.trajectory_interval * abs(sc.walls.v) * sc.dynamics.dt / sc.shell.length
        assert abs(report["L_over_L0"].iloc[0] - at) <= frame_dx / 2 + 1e-9  # the nearest saved state
        row = table[(table["label"] == label) & (table["at"] == at)].iloc[0]
        # the free end springs back: away from the fixed wall, its speed peaking after the release
        assert row["v_peak"] > 0 and report["z_free"].iloc[-1] > report["z_free"].iloc[0]
        # the stored energy relaxes: the fitted floor is below the start
        e = report["E_total"].to_numpy()
        assert row["e_min"] < 1 and e[-1] < e[0]
        assert row["tau"] > 0 and report["t_release"].iloc[-1] == pytest.approx(
            tables.TABLE[name]["tiny"]["release"]["time"]
        )


def test_set_applies_to_every_point():
    """--set KEY=VALUE: parsed with types, applied after the size's changes to every point."""
    extra = cli_reproduce.parse_set(
        [
            "shell.L0=40",
            "shell.plasticity=softening",
            "run.report_interval=100",
            "shell.excluded_volume=false",
            "dynamics.seed=2",
            "walls.v=-0.1",
        ]
    )
    assert extra == {
        "shell.L0": 40.0,
        "shell.plasticity": "softening",
        "run.report_interval": 100,
        "shell.excluded_volume": False,
        "dynamics.seed": 2,
        "walls.v": -0.1,
    }
    # an integer key stays an integer (it was once read as 2.0 and refused by the scene)
    assert type(extra["dynamics.seed"]) is int
    (seeded,) = scaling.points("response_thin", "scaled", extra={"dynamics.seed": extra["dynamics.seed"]})
    assert scene_from_dict(seeded.tables).dynamics.seed == 2
    for p in scaling.points("modemap_thick", "scaled", extra={"shell.L0": 40.0}):
        s = scene_from_dict(p.tables)
        assert s.shell.L0 == 40.0 and s.shell.t == 2.3 and s.shell.R0 == 20.0


def test_bad_set_is_refused_before_running(capsys):
    """A --set the scene refuses ends the command with 2 and names the key, before anything runs."""
    args = parse_args(
        [
            "reproduce",
            "response_thin",
            "--size",
            "scaled",
            "--set",
            "dynamics.seed=2.5",
            "--out",
            "/nonexistent",
        ]
    )
    assert _main(args) == 2
    assert "dynamics.seed: expected an integer, got 2.5" in capsys.readouterr().err
