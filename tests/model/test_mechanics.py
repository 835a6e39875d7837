"""Mechanics against the continuum limit: the linear-regime stiffness of the
shell, and the balance of the two walls' forces under slow compression."""

import math

import numpy as np
import openmm
import pandas as pd
import pytest
from shells import ELASTIC

from omm_coreshell import Run, build_system, make_context, scene_from_dict

SCENE = ELASTIC


def wall_force(ctx, built):
    f = ctx.getState(getForces=True, groups={built.groups["wall_moving"]}).getForces(asNumpy=True)._value
    return -f[:, 2].sum()


def shell_length(x, built):
    lo, hi = built.lattice.end_rings
    return x[hi, 2].mean() - x[lo, 2].mean()


def test_linear_stiffness_matches_young_modulus():
    """F = (Y2D P / L0) (L0 - L_shell) at small strain, Y2D = 2 ks / sqrt(3) of a triangular spring
    lattice (Poisson ratio 1/3: the free ends let the shell widen), P the ring's perimeter.

    Quasi-static: the moving wall is stepped in and the energy minimised at each position; the
    shell's own length (mean z of the end rings) excludes the soft walls' indentation."""
    built = build_system(scene_from_dict(SCENE))
    ctx = make_context(built, "Reference")
    z0 = built.wall_z0[1]
    L, F = [], []
    for strain in (0.0005, 0.001, 0.0015, 0.002):
        ctx.setParameter("wall_moving_z", z0 - strain * built.lattice.length - 0.2)
        openmm.LocalEnergyMinimizer.minimize(ctx, 1e-4, 20000)
        x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
        L.append(shell_length(x, built))
        F.append(wall_force(ctx, built))
    slope = -np.polyfit(L, F, 1)[0]
    s = built.scene.shell
    perimeter = s.n_per_ring * 2 * s.R0 * math.sin(math.pi / s.n_per_ring)
    expected = (2 * s.ks / math.sqrt(3)) * perimeter / built.lattice.length
    assert slope == pytest.approx(expected, rel=0.03)


@pytest.mark.parametrize("friction", [0.2, 5.0])
def test_wall_forces_balance_up_to_the_langevin_drag(tmp_path, friction):
    """Slow compression (the sound crossing time L0/c ~ 0.03 tau is far shorter than the run): the
    two walls hold the shell with equal and opposite forces, except for the thermostat's drag on a
    shell whose centre of mass moves at v/2: F_wall - F_wall_fixed = gamma M |v| / 2 on average."""
    v = -0.05
    scene = scene_from_dict(
        {
            **SCENE,
            "dynamics": {"temperature": 0.001, "friction": friction},
            "walls": {"v": v, "target": 0.99},
            "run": {"report_interval": 50, "trajectory_interval": 10**6},
        }
    )
    Run(scene, tmp_path / "run", progress=False).run()
    rep = pd.read_csv(tmp_path / "run" / "report.csv")
    late = rep[rep.step > rep.step.max() / 2]
    assert late.F_wall.mean() > 500  # really compressed
    drag = friction * scene.shell.n_beads * scene.dynamics.mass * abs(v) / 2
    assert (late.F_wall - late.F_wall_fixed).mean() == pytest.approx(
        drag, rel=0.25, abs=0.02 * late.F_wall.mean()
    )


@pytest.mark.parametrize("ends", ["free", "clamped"])
def test_end_rings_free_or_clamped(ends):
    """Compressed and relaxed: the middle of the shell widens by the Poisson expansion (nu = 1/3:
    dR/R0 = strain/3); free end rings slide out radially too (less than the middle: an end ring has
    4 neighbours, measured 0.55 of it), clamped ones stay at R0."""
    built = build_system(scene_from_dict({**SCENE, "walls": {"v": -0.05, "ends": ends}}))
    ctx = make_context(built, "Reference")
    strain = 0.002
    ctx.setParameter("wall_moving_z", built.wall_z0[1] - strain * built.lattice.length - 0.2)
    openmm.LocalEnergyMinimizer.minimize(ctx, 1e-4, 20000)
    x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
    lo, hi = built.lattice.end_rings
    R0 = built.scene.shell.R0
    end_radius = np.hypot(x[hi, 0], x[hi, 1]).mean()
    real_strain = 1 - shell_length(x, built) / built.lattice.length
    middle = built.lattice.ring == built.lattice.n_rings // 2
    mid_radius = np.hypot(x[middle, 0], x[middle, 1]).mean()
    assert (mid_radius - R0) / R0 == pytest.approx(real_strain / 3, rel=0.1)
    if ends == "free":
        assert 0.4 * (mid_radius - R0) < end_radius - R0 < mid_radius - R0
    else:
        assert abs(end_radius - R0) < 0.05 * (mid_radius - R0)
