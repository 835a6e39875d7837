"""The quasi-static protocol against systems with known answers: a snap-through truss (closed form), the
lattice's modulus on the elastic branch, and every converged state's forces recomputed independently."""

import math

import numpy as np
import pytest
from toys import Column, Truss

from omm_coreshell import build_system, make_context, replace, scene_from_dict
from omm_coreshell.run.precondition import shell_preconditioner
from omm_coreshell.run.quasistatic import Quasistatic, QuasistaticSettings
from omm_coreshell.run.relax import relax, residuals


def test_the_truss_snaps_at_its_closed_form_load():
    """Lowering the control point, the truss snaps where R'(y) = ks: the event is located within the
    smallest increment, the load before it is the branch's, and the energy released is the drop
    between the two branches' closed-form energies."""
    t = Truss()
    settings = QuasistaticSettings(tolerance=1e-8, increment=0.05, min_increment=1e-6, imperfection_size=1e-6)
    q = Quasistatic(t.context(), settings, lambda z: z, t.groups)
    q.start()
    rows = []
    while q.L > -0.5:
        rows.append(q.advance())
    y_s, u_s, P_s = t.snap()
    assert len(q.events) == 1
    e = q.events[0]
    assert e.L_before > u_s > e.L_after  # the snap lies inside the refined increment
    assert e.L_before - e.L_after <= settings.min_increment * (1 + 1e-9)
    assert e.F_before == pytest.approx(t.R(t.near_branch(e.L_before)), abs=1e-5)
    assert e.F_after == pytest.approx(t.R(t.far_branch(e.L_after)), abs=1e-5)
    released = t.energy(t.near_branch(e.L_before), e.L_before) - t.energy(t.far_branch(e.L_after), e.L_after)
    assert e.released == pytest.approx(released, rel=1e-4)
    # increments shrink on the way to the snap and grow again after it
    sizes = [r.dL for r in rows]
    k = next(i for i, r in enumerate(rows) if r.event is not None)
    assert sizes[0] == settings.increment and min(sizes[:k]) < 0.01 * settings.increment
    assert sizes[-1] == settings.increment
    # no event away from the snap; every accepted state converged, with its walls in balance
    assert sum(r.event is not None for r in rows) == 1
    assert all(r.relaxed.converged for r in rows)
    assert all(abs(r.F_wall - r.F_wall_fixed) <= settings.tolerance * math.sqrt(3) for r in rows)


def test_no_snap_where_the_loading_spring_is_stiffer_than_the_truss_is_soft():
    """With ks > R'(0) = 2k (l0 - a)/a the truss passes through flat continuously: no event."""
    t = Truss(ks=30.0)
    assert 2 * t.k * (t.l0 - t.a) / t.a < t.ks
    q = Quasistatic(t.context(), QuasistaticSettings(tolerance=1e-8, increment=0.05), lambda z: z, t.groups)
    q.start()
    while q.L > -0.5:
        q.advance()
    assert q.events == []


SHELL = {
    "shell": {"R0": 5.0, "L0": 16.0, "t": 0.23, "excluded_volume": False},
    "walls": {"v": -0.05, "target": 0.95},
    "dynamics": {"temperature": 0.0},
    "run": {"platform": "Reference"},
}


@pytest.mark.parametrize("preconditioned", [False, True], ids=["plain", "preconditioned"])
def test_elastic_branch_has_the_lattice_modulus_and_every_state_is_relaxed(preconditioned):
    """F = (Y2D P / L0) (L0 - L_shell) on the elastic branch, Y2D = 2 ks / sqrt(3) (docs/model.md), P the
    ring's perimeter, through the protocol's own increments; and each relaxed state, recomputed by
    OpenMM's Custom forces in a fresh Context (not the compiled force the protocol ran with), has
    every bead's force below the tolerance.  With and without the preconditioner (the runs' relaxation
    has it)."""
    scene = scene_from_dict(SHELL)
    built = build_system(scene)
    check = build_system(replace(scene, **{"run.forces": "custom"}))
    assert built.compiled and not check.compiled
    ctx, other = make_context(built), make_context(check)
    tol = 1e-2
    q = Quasistatic(
        ctx,
        QuasistaticSettings(tolerance=tol, increment=0.01),
        built.wall_length,
        built.groups,
        precondition=shell_preconditioner(built, ctx) if preconditioned else None,
    )
    ctx.setParameter("wall_moving_z", built.wall_z0[1] - 0.3)  # past the walls' soft first contact
    q.start()
    lo, hi = built.lattice.end_rings
    L, F = [], []
    while q.L > (1 - 0.003) * built.lattice.length - 0.3:
        inc = q.advance()
        x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
        other.setParameter("wall_moving_z", ctx.getParameter("wall_moving_z"))
        other.setPositions(x)
        fmax, net = residuals(other.getState(getForces=True).getForces(asNumpy=True)._value)
        assert inc.relaxed.converged and fmax <= tol and net <= tol * math.sqrt(built.lattice.n_beads)
        assert fmax == pytest.approx(inc.relaxed.max_force, rel=1e-3, abs=1e-9)
        L.append(x[hi, 2].mean() - x[lo, 2].mean())
        F.append(inc.F_wall)
    assert q.events == [] and len(L) >= 3
    slope = -np.polyfit(L, F, 1)[0]
    s = scene.shell
    perimeter = s.n_per_ring * 2 * s.R0 * math.sin(math.pi / s.n_per_ring)
    assert slope == pytest.approx((2 * s.ks / math.sqrt(3)) * perimeter / built.lattice.length, rel=0.03)


@pytest.mark.parametrize("carried", [False, True], ids=["beads-left", "beads-carried"])
def test_a_try_longer_than_the_wall_gap_starts_from_the_carried_beads(carried):
    """A column between two WCA walls, its moving wall advanced by 1.2 sigma in one try, more than
    its end bead's gap of 1.0: with the beads in the wall's range carried with it, the try relaxes to
    the closed-form equilibrium (the load at which the walls are L apart); left where they were, the
    end bead starts behind the wall, at an energy far past the line search's reach, and the
    relaxation gives up at once (the full-size shell's tries of 1e-3 of L0 after its first buckle,
    where the end ring's gap was 0.31 sigma)."""
    c = Column(b=3.0)
    ctx = c.context()
    settings = QuasistaticSettings(tolerance=1e-6, increment=1.2, min_increment=1.2, imperfection_size=0.0)
    carry = c.wall_range if carried else None
    q = Quasistatic(ctx, settings, lambda z: z, c.groups, carry_range=carry, force_floor=0.0)
    ctx.setParameter("wall_moving_z", c.D0 - 0.3)
    q.start()
    x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
    assert 0.9 < q.L - x[-1, 2] < 1.1  # the gap, below the try's 1.2
    row = q.advance()
    if carried:
        assert row.relaxed.converged and row.F_wall == pytest.approx(c.load(row.L), rel=1e-6)
    else:
        assert not row.relaxed.converged and row.relaxed.evaluations == 1 and row.F_wall < 0


@pytest.mark.parametrize("increment", [0.05, 0.2])
def test_the_known_snap_is_not_tried_again(increment):
    """Rows after a try that snapped go at most half the way to its wall position (the bracket): on
    the truss the accepted increments and the located snap are those of trying each row's own
    increment first (and within the closed form's), for fewer tries and evaluations."""
    runs = {}
    for bracket in (False, True):
        t = Truss()
        settings = QuasistaticSettings(
            tolerance=1e-8, increment=increment, min_increment=1e-6, imperfection_size=1e-6
        )
        q = Quasistatic(t.context(), settings, lambda z: z, t.groups, bracket=bracket)
        q.start()
        rows = []
        while not q.events:
            rows.append(q.advance())
        runs[bracket] = rows, q.events[0], q.evaluations
    (plain, e0, n0), (bracketed, e1, n1) = runs[False], runs[True]
    assert np.allclose([r.dL for r in bracketed], [r.dL for r in plain], rtol=0, atol=1e-12)
    assert e1.L_before == pytest.approx(e0.L_before, abs=1e-12)
    u_s = Truss().snap()[1]
    assert e1.L_before > u_s > e1.L_after and e1.L_before - e1.L_after <= 1e-6 * (1 + 1e-9)
    assert sum(r.tries for r in bracketed) < sum(r.tries for r in plain) and n1 < 0.8 * n0
    assert q.progress.bound is None  # the snap cleared it


def test_a_try_that_is_certainly_a_snap_is_cut_short_with_the_same_increments():
    """With force_floor = 0 (the walls only push) a try that will be refined stops once its energy
    proves it a snap; every accepted increment, the event and the final state are those of relaxing
    every try to the end, for fewer evaluations where the increment was refined."""
    scene = replace(scene_from_dict(SHELL), **{"run.platform": "CPU", "run.threads": 1})
    built = build_system(scene)
    settings = QuasistaticSettings(tolerance=1e-2, increment=0.04, min_increment=2e-3)

    def compress(floor):
        ctx = make_context(built)
        q = Quasistatic(ctx, settings, built.wall_length, built.groups, force_floor=floor)
        ctx.setParameter("wall_moving_z", built.wall_z0[1] - 0.3)  # past the walls' soft first contact
        q.start()
        rows = []
        while not q.events and len(rows) < 40:
            rows.append(q.advance())
        return rows, ctx.getState(getPositions=True).getPositions(asNumpy=True)._value

    full, x_full = compress(None)
    short, x_short = compress(0.0)
    assert full[-1].event is not None and full[-1].tries >= 2  # ends on a refined snap
    assert [(r.L, r.dL, r.F_wall, r.released, r.tries) for r in short] == [
        (r.L, r.dL, r.F_wall, r.released, r.tries) for r in full
    ]
    assert short[-1].event == full[-1].event
    assert np.array_equal(x_short, x_full)
    # the tries thrown away (all but the last relaxation and its two wall-force evaluations)
    thrown = [r.evaluations - r.relaxed.evaluations - 2 for r in (short[-1], full[-1])]
    assert thrown[0] < 0.5 * thrown[1]
    assert all(a.evaluations == b.evaluations for a, b in zip(short, full) if a.tries == 1)


def test_relax_meets_the_tolerance_where_openmm_s_own_test_does_not():
    """OpenMM's LocalEnergyMinimizer stops at an rms force per bead (|g|/sqrt(N)) of its tolerance, so a
    bead may keep a larger force; relax() bounds the largest."""
    import openmm

    built = build_system(scene_from_dict(SHELL))
    ctx = make_context(built)
    ctx.setParameter("wall_moving_z", built.wall_z0[1] - 0.35)
    x0 = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
    openmm.LocalEnergyMinimizer.minimize(ctx, 1e-2, 0)
    f = ctx.getState(getForces=True).getForces(asNumpy=True)._value
    rms_per_bead = math.sqrt((f * f).sum() / len(f))
    assert rms_per_bead <= 1e-2 < residuals(f)[0]
    ctx.setPositions(x0)
    r = relax(ctx, 1e-2)
    assert r.converged and residuals(ctx.getState(getForces=True).getForces(asNumpy=True)._value)[0] <= 1e-2


def test_seed_zero_draws_other_imperfections_each_run_and_keeps_them_for_a_resume():
    """dynamics.seed = 0 means a different stream every run, for the quasistatic seeding as for the
    thermostat; the seed drawn is in the protocol's state, so a resume draws what the run would."""
    t = Truss()
    settings = QuasistaticSettings(tolerance=1e-8, increment=0.05, seed=0)
    a = Quasistatic(t.context(), settings, lambda z: z, t.groups)
    b = Quasistatic(t.context(), settings, lambda z: z, t.groups)
    assert a.progress.seed != b.progress.seed and a.progress.seed > 0
    c = Quasistatic(t.context(), settings, lambda z: z, t.groups)
    c.load_state_dict(a.state_dict())
    assert c.progress.seed == a.progress.seed
    fixed = Quasistatic(
        t.context(), QuasistaticSettings(tolerance=1e-8, increment=0.05, seed=3), lambda z: z, t.groups
    )
    assert fixed.progress.seed is None  # a scene's own seed is used as it is
