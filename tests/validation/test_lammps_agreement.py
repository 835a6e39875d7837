"""OpenMM against LAMMPS on the same model (omm_coreshell.validation.lammps_model): every energy
term, the forces and the wall forces at one deformed configuration that reaches every term; and the
quasi-static protocol's relaxed states against LAMMPS's minimiser.  Skips cleanly when the
``lammps`` package cannot be started here."""

import math

import numpy as np
import pytest
from shells import BASE, deformed  # noqa: E402

from omm_coreshell import build_system, make_context, replace, scene_from_dict  # noqa: E402
from omm_coreshell.run.precondition import shell_preconditioner  # noqa: E402
from omm_coreshell.run.quasistatic import Quasistatic  # noqa: E402
from omm_coreshell.validation import lammps_model  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        lammps_model.lammps_available() is not None,
        reason=f"LAMMPS unavailable: {lammps_model.lammps_available()}",
    ),
]


def _openmm(built, x, wall_z):
    ctx = make_context(built, "Reference")
    ctx.setPositions(x)
    ctx.setParameter("wall_fixed_z", wall_z[0])
    ctx.setParameter("wall_moving_z", wall_z[1])
    energies = {
        name: ctx.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value
        for name, g in built.groups.items()
    }
    fz = {
        name: ctx.getState(getForces=True, groups={g}).getForces(asNumpy=True)._value[:, 2].sum()
        for name, g in built.groups.items()
        if name.startswith("wall")
    }
    forces = ctx.getState(getForces=True).getForces(asNumpy=True)._value
    return energies, fz, forces


@pytest.mark.parametrize("plasticity", ["softening", "none"])
def test_lammps_energies_and_forces_match_openmm(tmp_path, plasticity):
    built = build_system(replace(scene_from_dict(BASE), **{"shell.plasticity": plasticity}))
    x = deformed(built)
    wall_z = (x[:, 2].min() - 0.3, x[:, 2].max() + 0.3)
    job = lammps_model.write_model(built, tmp_path, positions=x, wall_z=wall_z)
    got = lammps_model.run_lammps(job, forces=True)
    e_omm, fz, f_omm = _openmm(built, x, wall_z)
    assert set(got["energies"]) == set(built.groups)
    for name, e in e_omm.items():
        assert e > 0, name  # the configuration reaches every term
        # the softening bend is a spline table in LAMMPS: 1e-8 relative at 18001 points
        assert got["energies"][name] == pytest.approx(e, rel=1e-8), name
    f_lmp = np.array(got["forces"])
    assert np.abs(f_lmp - f_omm).max() <= 1e-8 * np.abs(f_omm).max()
    # LAMMPS reports the force on each wall: the moving wall is pushed out (+z), the fixed one (-z)
    assert got["wall_force"]["wall_moving"] == pytest.approx(-fz["wall_moving"], rel=1e-9)
    assert got["wall_force"]["wall_fixed"] == pytest.approx(-fz["wall_fixed"], rel=1e-9)


def test_bend_table_is_the_softening_energy():
    """The table rows against the closed form beyond yield (docs/model.md), and F = -dE/dtheta per degree."""
    kb, y, t0 = 100.0, np.deg2rad(10), 2.9
    rows = np.loadtxt(lammps_model.bend_table(t0, kb, y, 1801).splitlines()[2:])
    d = np.abs(np.deg2rad(rows[:, 1]) - t0)
    closed = np.where(d <= y, 0.5 * kb * d**2, kb * y**2 / 2 + kb * y * (d - y) + (kb / 2) * (d - y) ** 2 / 2)
    assert np.allclose(rows[:, 2], closed, rtol=1e-12, atol=1e-9)
    fd = -np.gradient(rows[:, 2], rows[:, 1])
    assert np.allclose(rows[1:-1, 3], fd[1:-1], atol=1e-3 * np.abs(rows[:, 3]).max())


def test_the_quasistatic_rows_are_lammps_s_minima(tmp_path):
    """The quasi-static protocol's accepted states (run/quasistatic.py, preconditioned L-BFGS, random
    imperfections, largest bead force 1e-3) against LAMMPS's ``minimize`` (cg, forcezero line search,
    to 1e-4) at the same wall positions from the same start: two minimisers in two engines reach one
    equilibrium per row, its energy to 3e-7 (LAMMPS's softening bend is a spline table: 1e-8) and
    the moving wall's force within the protocol's bound on the walls' imbalance, tol sqrt(N)."""
    tol = 1e-3
    scene = replace(
        scene_from_dict(BASE),
        **{
            "walls.protocol": "quasistatic",
            "walls.increment": 0.01,
            "walls.force_tolerance": tol,
            "dynamics.temperature": 0.01,
            "run.platform": "CPU",
        },
    )
    built = build_system(scene)
    ctx = make_context(built)
    q = Quasistatic.for_scene(built, ctx, precondition=shell_preconditioner(built, ctx))
    q.start()
    rows, walls = [], []
    for _ in range(6):
        rows.append(q.advance())
        walls.append(ctx.getParameter("wall_moving_z"))
    assert q.events == [] and rows[-1].F_wall > rows[0].F_wall > 0  # one loaded branch, no snap
    x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
    job = lammps_model.write_model(built, tmp_path, wall_z=built.wall_z0)
    got = lammps_model.minimize_lammps(
        job, walls, tol / 10, style="cg", modify="line forcezero", carry_range=scene.walls.range
    )
    assert [s["stop"] for s in got["steps"]] == ["force tolerance"] * len(rows)
    balance = tol * math.sqrt(built.lattice.n_beads)  # the protocol's bound on |sum F_z|
    for r, s in zip(rows, got["steps"]):
        assert s["max_force"] <= tol / 10
        assert s["energy"] == pytest.approx(r.relaxed.energy, rel=3e-7)
        assert abs(s["wall_force"] - r.F_wall) <= balance
    assert np.abs(np.array(got["positions"]) - x).max() < 1e-3
