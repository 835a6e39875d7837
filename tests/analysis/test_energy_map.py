"""Per-bead energies: their sums are the OpenMM force-group energies (Reference platform,
double precision) on deformed configurations where every term is active."""

import numpy as np
import pytest

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.analysis.energy_map import bead_energies, region_energies
from omm_coreshell.model.plasticity import bend_force, set_bend_rest_angles
from omm_coreshell.run.wall_track import wall_position, wall_track

BASE = {
    "shell": {"R0": 4.0, "L0": 8.0, "ks": 2e3, "kb": 50.0, "excluded_volume": True},
    "core": {"R_in": 3.0},
    "walls": {"v": -0.01, "target": 0.9},
    "dynamics": {"temperature": 0.0},
}

VARIANTS = {
    "elastic": {},
    "softening": {"shell": {"plasticity": "softening", "yield_angle": 5.0}},
    "permanent_set-study-clamped": {
        "shell": {"plasticity": "permanent_set", "yield_angle": 5.0, "rest_angles": "study"},
        "walls": {"ends": "clamped"},
    },
}


def scene_for(variant):
    d = {k: dict(v) for k, v in BASE.items()}
    for k, v in VARIANTS[variant].items():
        d[k].update(v)
    return scene_from_dict(d)


def deformed(built, seed):
    """Squeezed axially (non-bonded beads inside the WCA range, end rings inside the walls'
    range), pushed onto the core on one side, bent and noisy."""
    rng = np.random.default_rng(seed)
    x = built.positions.copy()
    x[:, 2] = x[:, 2] * 0.6 - 0.1
    x[:, :2] *= (1 + 0.06 * np.sin(1.3 * x[:, 2]) - 0.18 * (x[:, 0] > 3.5))[:, None]
    return x + rng.normal(scale=0.1, size=x.shape)


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("seed", [0, 1])
def test_bead_energies_sum_to_group_energies(variant, seed):
    built = build_system(scene_for(variant))
    x = deformed(built, seed)
    z_moving = built.wall_z0[1] * 0.6 - 0.3
    ctx = make_context(built, "Reference")
    ctx.setPositions(x)
    ctx.setParameter("wall_moving_z", z_moving)
    per_bead = bead_energies(x, built, wall_moving_z=z_moving)
    assert set(per_bead) == set(built.groups)
    for term, group in built.groups.items():
        e_mm = ctx.getState(getEnergy=True, groups={group}).getPotentialEnergy()._value
        assert per_bead[term].shape == (built.lattice.n_beads,)
        assert e_mm > 0, f"{term} is not exercised by this configuration"
        assert per_bead[term].sum() == pytest.approx(e_mm, rel=1e-9, abs=1e-9), term


def test_moved_rest_angles_are_used():
    # permanent_set moves theta0 during a run: with changed rest angles in the Context, the
    # per-bead bending energy given the same rest angles still sums to the group energy
    built = build_system(scene_for("permanent_set-study-clamped"))
    x = deformed(built, 2)
    rng = np.random.default_rng(5)
    theta0 = built.rest_angles + rng.normal(scale=0.05, size=built.rest_angles.shape)
    _, bend = bend_force(built.system)  # a CustomAngleForce or the compiled ShellForce (run.forces)
    set_bend_rest_angles(bend, built.lattice.angles, theta0, np.arange(len(theta0)))
    ctx = make_context(built, "Reference")
    ctx.setPositions(x)
    e_mm = ctx.getState(getEnergy=True, groups={built.groups["bend"]}).getPotentialEnergy()._value
    e = bead_energies(x, built, rest_angles=theta0)["bend"].sum()
    assert e == pytest.approx(e_mm, rel=1e-9)
    assert abs(bead_energies(x, built)["bend"].sum() - e_mm) > 1e-6 * e_mm


def test_stretch_energy_is_shared_by_both_beads():
    # one bead displaced radially: its six bonds carry all the stretching energy, half of which is
    # its own and the other half is spread over its six neighbours
    built = build_system(scene_for("elastic"))
    x = built.positions.copy()
    i = built.lattice.index(4, 2 * 5)
    x[i, :2] *= 1.05
    e = bead_energies(x, built)["stretch"]
    neighbours = np.unique(built.lattice.bonds[(built.lattice.bonds == i).any(axis=1)])
    neighbours = neighbours[neighbours != i]
    assert len(neighbours) == 6
    assert e[i] == pytest.approx(e[neighbours].sum())
    others = np.setdiff1d(np.arange(len(e)), np.append(neighbours, i))
    assert np.all(e[others] == 0)


def test_region_energies_split_the_total():
    built = build_system(scene_for("softening"))
    x = deformed(built, 3)
    e = bead_energies(x, built)
    top = x[:, 2] > np.median(x[:, 2])
    a, b = region_energies(e, top), region_energies(e, ~top)
    for term in e:
        assert a[term] + b[term] == pytest.approx(e[term].sum())
    assert a["Eb_Es"] == pytest.approx(e["bend"][top].sum() / e["stretch"][top].sum())


def test_wall_position_is_the_chunk_mid_time():
    built = build_system(scene_for("elastic"))
    w, d = built.scene.walls, built.scene.dynamics
    step = 7 * w.update_interval
    assert wall_position(built, step) == pytest.approx(
        built.wall_z0[1] + w.v * d.dt * (step - w.update_interval / 2)
    )


@pytest.mark.parametrize("protocol", ["steady", "quasistatic", "adaptive"])
def test_the_wall_energy_of_each_frame_is_the_report_s(tmp_path, protocol):
    """Each frame's wall energy, from the beads and the moving wall's position (wall_track), is the
    E_wall of its row that OpenMM computed while running: for a quasistatic or adaptive wall the
    position comes from the rows, not from L0 + v t (which puts such a wall far past the shell)."""
    import mdtraj as md
    import pandas as pd

    from omm_coreshell import Run

    tables = {
        "shell": {"R0": 3.0, "L0": 6.0},
        "core": {"R_in": 2.0},
        "walls": {"v": -0.1, "target": 0.97},
        "dynamics": {"temperature": 0.01},
        "run": {"platform": "Reference", "report_interval": 200, "trajectory_interval": 200},
    }
    if protocol != "steady":
        tables["walls"]["protocol"] = protocol
    if protocol == "quasistatic":
        tables["run"].update(report_interval=10, trajectory_interval=10)
    scene = scene_from_dict(tables)
    Run(scene, tmp_path / "r", progress=False).run()
    report = pd.read_csv(tmp_path / "r" / "report.csv").set_index("step")
    traj = md.load(str(tmp_path / "r" / "trajectory.dcd"), top=str(tmp_path / "r" / "topology.pdb"))
    built = build_system(scene)
    z = wall_track(built, report.reset_index())
    every = scene.run.trajectory_interval
    steps = [every * (k + 1) for k in range(traj.n_frames)]
    assert report.E_wall[steps].min() > 0  # the walls touch the shell at every frame compared
    for step, x in zip(steps, traj.xyz.astype(float)):
        e = bead_energies(x, built, wall_moving_z=z(step))
        wall = e["wall_fixed"].sum() + e["wall_moving"].sum()
        # the frames are float32 (the WCA's steep r^-13 turns 1e-7 sigma into 1e-4 of the energy)
        assert wall == pytest.approx(report.E_wall[step], rel=2e-3)
