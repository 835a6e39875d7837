"""Release experiments: the relaxation fit on synthetic data, energy steps, a real release that
recoils with no wall force left, the choice of the start state, and clear errors."""

from functools import partial

import mdtraj as md
import numpy as np
import pandas as pd
import pytest
from shells import TINY, scene

from omm_coreshell import Run, build_system, make_context
from omm_coreshell.analysis.relaxation import energy_steps, fit_relaxation, relaxation_model, untying_frames
from omm_coreshell.cli.main import main, parse_args
from omm_coreshell.model.scene import SceneError
from omm_coreshell.run.folder import REST_ANGLES_FILE, load_rest_angles
from omm_coreshell.run.release import (
    ReleaseError,
    ReleaseRun,
    build_release_system,
    find_start,
    load_release_scene,
    read_release,
    release_run,
    release_scene,
)

# 130 beads with a core; buckles between L/L0 = 0.9 and 0.85; ~1 s to compress on the CPU platform.
small = partial(scene, TINY)


@pytest.fixture(scope="module")
def compressed(tmp_path_factory):
    out = tmp_path_factory.mktemp("compress") / "run"
    Run(small(), out, progress=False).run()
    return out


# ------------------------------------------------------------------------------------- the fit
def test_fit_recovers_known_parameters_with_honest_errors():
    """40 noisy data sets: estimates within 4 standard errors each, and the true value inside
    +-2 errors in most of them (the errors are neither far too small nor far too large)."""
    a, tau, e_min, noise = 0.35, 4.0, 0.62, 0.004
    t = np.linspace(0, 30, 150)
    inside = {"a": 0, "tau": 0, "e_min": 0}
    for seed in range(40):
        y = relaxation_model(t, a, tau, e_min) + np.random.default_rng(seed).normal(0, noise, t.size)
        fit = fit_relaxation(t, y)
        assert fit.fits and fit.message == "" and fit.r2 > 0.99
        for name, true in (("a", a), ("tau", tau), ("e_min", e_min)):
            est, err = getattr(fit, name), getattr(fit, name + "_err")
            assert 0 < err < 0.05 * abs(true)
            assert abs(est - true) < 4 * err, (seed, name, est, err)
            inside[name] += abs(est - true) < 2 * err
    assert all(n >= 32 for n in inside.values()), inside  # 95% expected; 80% required


@pytest.mark.parametrize("case", ["noise", "oscillation", "too_few"])
def test_fit_says_when_the_data_do_not_fit(case):
    t = np.linspace(0, 20, 200)
    rng = np.random.default_rng(2)
    y = {
        "noise": 0.7 + rng.normal(0, 0.01, t.size),
        "oscillation": 0.7 + 0.1 * np.sin(2.0 * t) + rng.normal(0, 0.005, t.size),
        "too_few": np.array([1.0, 0.8, 0.7]),
    }[case]
    fit = fit_relaxation(t[: y.size], y)
    assert not fit.fits
    assert "R^2" in fit.message or "not determined" in fit.message or "too few" in fit.message
    assert "DOES NOT FIT" in str(fit)
    if case != "too_few":
        assert fit.r2 < 0.5


def test_energy_steps_found_where_they_are_and_nowhere_else():
    t = np.linspace(0, 20, 201)
    rng = np.random.default_rng(4)
    smooth = relaxation_model(t, 0.4, 3.0, 0.6)
    y0 = smooth + rng.normal(0, 0.003, t.size)
    fit = fit_relaxation(t, y0)
    assert energy_steps(t, y0, smooth=relaxation_model(t, fit.a, fit.tau, fit.e_min))["t"].size == 0
    y = y0 - 0.05 * (t > 9.03) - 0.08 * (t > 14.03)
    found = energy_steps(t, y)
    assert np.allclose(found["t"], [9.05, 14.05], atol=0.06)
    assert np.allclose(found["drop"], [0.05, 0.08], atol=0.015)


def test_untying_is_where_the_sagging_count_falls():
    steps = np.array([0, 100, 200, 300, 400, 500])
    assert list(untying_frames(steps, np.array([2, 2, 1, 1, 1, 0]))) == [200, 500]
    assert untying_frames(steps, np.array([1, 1, 2, 2, 2, 2])).size == 0


# ------------------------------------------------------------------------------------- the run
def test_released_shell_recoils_and_no_wall_force_remains(compressed, tmp_path):
    scene = small()
    out, start = release_run(compressed, 0.85, 2.0, tmp_path / "rel", progress=False, report_interval=5)
    assert start.kind == "checkpoint" and start.velocities is not None
    assert start.L_over_L0 == pytest.approx(scene.L_over_L0(scene.n_steps * scene.dynamics.dt), abs=1e-12)
    rep = pd.read_csv(out / "report.csv")
    assert rep.t_release.iloc[0] == 0.0 and rep.step.iloc[0] == start.step
    # the free end moves away from the fixed wall, by more than half the compression
    travel = scene.shell.length - rep.L_shell.iloc[0]
    assert rep.z_free.iloc[-1] - rep.z_free.iloc[0] > 0.5 * travel
    # the elastic energy falls
    elastic = rep.E_stretch + rep.E_bend
    assert elastic.iloc[-1] < 0.1 * elastic.iloc[0]
    # v_recoil is the time derivative of z_free (trapezoid rule over 5-step rows)
    integral = (
        0.5 * (rep.v_recoil.to_numpy()[1:] + rep.v_recoil.to_numpy()[:-1]) * np.diff(rep.time.to_numpy())
    )
    assert np.sum(integral) == pytest.approx(rep.z_free.iloc[-1] - rep.z_free.iloc[0], rel=0.05)
    # z_free is the top ring's mean z in the trajectory's frames
    lat = build_system(scene).lattice
    traj = md.load(out / "trajectory.dcd", top=out / "topology.pdb")
    frame_steps = (
        start.step // scene.run.trajectory_interval + 1 + np.arange(traj.n_frames)
    ) * scene.run.trajectory_interval
    row = rep.set_index("step").loc[frame_steps]
    assert np.allclose(row.z_free, traj.xyz[:, lat.end_rings[1], 2].mean(axis=1), atol=1e-5)
    # no moving wall: the report says 0, the System has no such force, and the net axial force on
    # the shell is the fixed wall's alone (internal forces cancel, the core pushes radially), while
    # a moving wall at the release position would push hard on the same configuration.
    assert (rep.F_wall == 0).all()
    released = build_release_system(scene)
    assert "wall_moving" not in [f.getName() for f in released.system.getForces()]
    ctx = make_context(released, "Reference")
    ctx.setPositions(start.positions)
    fz = ctx.getState(getForces=True).getForces(asNumpy=True)._value[:, 2].sum()
    fz_fixed = (
        ctx.getState(getForces=True, groups={released.groups["wall_fixed"]})
        .getForces(asNumpy=True)
        ._value[:, 2]
        .sum()
    )
    full = build_system(scene)
    cctx = make_context(full, "Reference")
    cctx.setPositions(start.positions)
    cctx.setParameter("wall_moving_z", full.wall_z0[1] + scene.walls.v * start.time)
    f_moving = (
        cctx.getState(getForces=True, groups={full.groups["wall_moving"]})
        .getForces(asNumpy=True)
        ._value[:, 2]
        .sum()
    )
    assert f_moving < -100.0
    assert abs(fz - fz_fixed) < 1e-6 * abs(f_moving)
    assert read_release(out)["kind"] == "checkpoint"
    # the analysis: the (reversible) softening shell releases nearly all its energy, exponentially
    from omm_coreshell.analysis.relaxation import analyze_release

    result = analyze_release(out, modes=False)
    fit = result["fit"]
    assert fit.fits and fit.e_min < 0.1 and 0 < fit.tau < 2.0
    assert result["v_peak"] == rep.v_recoil.max() > 0
    assert (out / "release.png").stat().st_size > 0 and pd.read_csv(out / "relax.csv").tau.iloc[0] == fit.tau


def test_release_from_the_nearest_frame(compressed, tmp_path):
    scene = small()
    interval = scene.run.trajectory_interval
    target = (
        scene.L_over_L0(2 * interval * scene.dynamics.dt)
        + 0.1 * abs(scene.walls.v) * interval * scene.dynamics.dt / scene.shell.length
    )
    start = find_start(compressed, target)
    assert start.kind == "frame" and start.step == 2 * interval and start.frame == 1
    frame = md.load_frame(str(compressed / "trajectory.dcd"), 1, top=str(compressed / "topology.pdb"))
    assert np.array_equal(start.positions, frame.xyz[0].astype(float))
    assert "trajectory frame 1" in start.describe() and "drawn at the scene's temperature" in start.describe()
    out = ReleaseRun(scene, start, tmp_path / "rel", 0.2, progress=False).run()
    first = pd.read_csv(out / "report.csv").iloc[0]
    assert first.step == 2 * interval and first.time == pytest.approx(2 * interval * scene.dynamics.dt)
    # velocities drawn at T* = 0.001 (130 beads: a sampling spread of ~10%)
    assert first.temperature == pytest.approx(scene.dynamics.temperature, rel=0.4)
    # the release folder's topology.pdb is the shell at the release, in sigma (PDB keeps 1e-4 nm)
    assert np.abs(md.load(str(out / "topology.pdb")).xyz[0] - start.positions).max() < 1e-3


@pytest.mark.parametrize(
    "protocol",
    [
        {"walls.protocol": "quasistatic", "walls.increment": 0.01, "run.trajectory_interval": 300},
        {"walls.protocol": "adaptive"},  # held most of the way: L0 + v (step dt) would be far off
    ],
    ids=["quasistatic", "adaptive"],
)
def test_release_of_a_quasistatic_or_adaptive_run_starts_where_its_rows_put_the_wall(tmp_path, protocol):
    """Such a wall's position is report.csv's, not L0 + v (step dt): the start's L/L0 and time are
    its row's, the range reached is the rows', and the released shell's first row holds that L."""
    run = small(**{"walls.target": 0.9, "run.report_interval": 100, **protocol})
    compressed = tmp_path / "c"
    Run(run, compressed, progress=False).run()
    rows = pd.read_csv(compressed / "report.csv").set_index("step")
    every = run.run.trajectory_interval
    frame_rows = rows.loc[[s for s in rows.index if s % every == 0 and s > 0]]
    aim = frame_rows.iloc[len(frame_rows) // 2]
    start = find_start(compressed, aim.L_over_L0 + 1e-5)
    assert start.kind == "frame" and start.step % every == 0
    assert start.L_over_L0 == pytest.approx(rows.L_over_L0[start.step], abs=1e-12)
    assert abs(start.L_over_L0 - aim.L_over_L0) < 1e-9  # the nearest frame is at the row aimed at
    assert start.time == pytest.approx(rows.time[start.step], abs=1e-12)
    end = rows.L_over_L0.iloc[-1]
    assert abs(run.L_over_L0(rows.index[-1] * run.dynamics.dt) - end) > 0.01  # the formula's is not it
    last = find_start(compressed, end)
    assert last.kind == "checkpoint" and last.L_over_L0 == pytest.approx(end, abs=1e-9)
    with pytest.raises(ReleaseError, match=f"to {end:.6g}"):
        find_start(compressed, end - 0.05)
    out = ReleaseRun(run, start, tmp_path / "rel", 0.05, progress=False).run()
    assert pd.read_csv(out / "report.csv").L.iloc[0] == pytest.approx(rows.L[start.step], abs=1e-9)


@pytest.mark.parametrize("at", [0.7, 1.05])
def test_release_at_an_unreached_length_is_a_clear_error(compressed, tmp_path, capsys, at):
    scene = small()
    reached = scene.L_over_L0(scene.n_steps * scene.dynamics.dt)
    with pytest.raises(ReleaseError, match=rf"never reached L/L0 = {at:g}.*to {reached:.6g}"):
        find_start(compressed, at)
    rc = main(
        parse_args(
            [
                "release",
                str(compressed),
                "--at",
                str(at),
                "--time",
                "1",
                "--out",
                str(tmp_path / "x"),
                "--quiet",
            ]
        )
    )
    assert rc == 2 and "never reached" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_permanent_set_release_carries_the_set_rest_angles(tmp_path):
    scene = small(**{"shell.plasticity": "permanent_set"})
    comp = tmp_path / "c"
    Run(scene, comp, progress=False).run()
    start = find_start(comp, 0.85)
    assert start.kind == "checkpoint"
    rest = load_rest_angles(comp / REST_ANGLES_FILE, start.step)
    assert np.array_equal(start.rest_angles, rest)
    built = build_system(scene)
    assert np.abs(rest - built.rest_angles).max() > np.deg2rad(10)
    out = ReleaseRun(scene, start, tmp_path / "r", 0.1, progress=False).run()
    # the release's first bending energy is the numpy energy about the set rest angles
    x = start.positions
    tri = built.lattice.angles
    u, w = x[tri[:, 0]] - x[tri[:, 1]], x[tri[:, 2]] - x[tri[:, 1]]
    theta = np.arccos(
        np.clip(np.sum(u * w, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1), -1, 1)
    )
    d, dy, kb = theta - rest, np.deg2rad(10), scene.shell.bending_stiffness
    e_np = (kb * (0.5 * d**2 - 0.5 * np.maximum(0, np.abs(d) - dy) ** 2)).sum()
    e_built = (
        kb
        * (
            0.5 * (theta - built.rest_angles) ** 2
            - 0.5 * np.maximum(0, np.abs(theta - built.rest_angles) - dy) ** 2
        )
    ).sum()
    first = pd.read_csv(out / "report.csv").iloc[0]
    assert first.E_bend == pytest.approx(e_np, rel=1e-4)
    assert abs(e_np - e_built) > 0.1 * e_np  # the set matters
    assert (out / REST_ANGLES_FILE).exists()
    with pytest.raises(ReleaseError, match="only from its checkpoint"):
        find_start(comp, 0.9)


def test_scene_with_a_release_table(tmp_path):
    text = """
[shell]
R0 = 2.0
L0 = 8.0
ks = 2000.0
kb = 50.0
[walls]
v = -0.2
target = 0.5
[dynamics]
temperature = 0.001
dt = 0.002
[run]
report_interval = 100
trajectory_interval = 500
[release]
at = 0.95
time = 0.2
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    scene, table = load_release_scene(path)
    assert scene.walls.target == 0.95 and table == {"at": 0.95, "time": 0.2}
    out, start = release_scene(path, tmp_path / "o", progress=False)
    assert out == tmp_path / "o" / "release" and start.kind == "checkpoint"
    assert abs(start.L_over_L0 - 0.95) < 1e-3
    rep = pd.read_csv(out / "report.csv")
    assert rep.t_release.iloc[-1] == pytest.approx(0.2, abs=scene.dynamics.dt)
    # a second call reuses the finished compression, and --overwrite replaces the release only
    mtime = (tmp_path / "o" / "compression" / "report.csv").stat().st_mtime_ns
    _, again = release_scene(path, tmp_path / "o", progress=False, overwrite=True)
    assert "was reused" in again.describe() and again.step == start.step
    assert (tmp_path / "o" / "compression" / "report.csv").stat().st_mtime_ns == mtime
    path.write_text(text.replace("time = 0.2", "time = 0.2\nspeed = 3"))
    with pytest.raises(SceneError, match="release.speed: unknown key"):
        load_release_scene(path)
    path.write_text(text.replace("time = 0.2", ""))
    with pytest.raises(SceneError, match="release.time: required"):
        load_release_scene(path)


def test_demo_release_scene_is_valid():
    from pathlib import Path

    scene, table = load_release_scene(Path(__file__).resolve().parents[2] / "systems" / "release_demo.toml")
    assert 0 < table["at"] < 1 and table["time"] > 0 and scene.walls.target == table["at"]
    # a plain run reads the same file as a compression, ignoring [release]
    from omm_coreshell import load_scene

    plain = load_scene(Path(__file__).resolve().parents[2] / "systems" / "release_demo.toml")
    assert plain.shell == scene.shell and plain.walls.v == scene.walls.v


def test_resumed_release_equals_a_straight_one(compressed, tmp_path):
    """A release stopped (here: a shorter one) and resumed to the full time writes the same rows and
    frames as one straight release; frames lie at the multiples of the interval after the release."""
    kw = dict(progress=False, report_interval=1, trajectory_interval=25)
    a, start = release_run(compressed, 0.85, 0.4, tmp_path / "a", **kw)
    b, _ = release_run(compressed, 0.85, 0.2, tmp_path / "b", **kw)
    # c as if killed at step +150 with its last checkpoint at +100: rows and frames past it are stale
    c, _ = release_run(compressed, 0.85, 0.3, tmp_path / "c", **kw)
    for name in ("checkpoint.chk", "state.xml", "checkpoint.sha256"):  # the older checkpoint, whole
        (c / name).write_bytes((b / name).read_bytes())
    for folder in (b, c):
        meta = (folder / "release.toml").read_text()
        (folder / "release.toml").write_text(
            meta.replace("duration = 0.2", "duration = 0.4").replace("duration = 0.3", "duration = 0.4")
        )
        ReleaseRun(None, None, folder, resume=True, progress=False).run()
    ra = pd.read_csv(a / "report.csv")
    ta = md.load(a / "trajectory.dcd", top=a / "topology.pdb")
    first = (start.step // 25 + 1) * 25
    steps = np.arange(first, start.step + 201, 25)
    for folder in (b, c):
        rb = pd.read_csv(folder / "report.csv")
        assert list(ra.step) == list(rb.step) == list(range(start.step, start.step + 201))
        assert np.abs(ra.values - rb.values).max() < 1e-9
        tb = md.load(folder / "trajectory.dcd", top=folder / "topology.pdb")
        assert ta.n_frames == tb.n_frames == steps.size
        assert np.abs(ta.xyz - tb.xyz).max() < 1e-6
    lat = build_system(small()).lattice
    assert np.allclose(
        ra.set_index("step").loc[steps].z_free, ta.xyz[:, lat.end_rings[1], 2].mean(1), atol=1e-5
    )
