"""The quasistatic protocol's stability test (run/stability.py) against an Euler strut's closed form:
the lowest Hessian eigenvalue of the straight strut under load, and the load at which a quasistatic
compression leaves the straight branch, which a relaxation alone never leaves."""

import math

import numpy as np
import pytest
from conftest import PLATFORMS
from scipy.optimize import brentq
from toys import Strut

from omm_coreshell import build_system, make_context, scene_from_dict
from omm_coreshell.run.precondition import shell_preconditioner
from omm_coreshell.run.quasistatic import UNSTABLE, Quasistatic, QuasistaticSettings
from omm_coreshell.run.relax import moving_beads, relax
from omm_coreshell.run.stability import lowest_curvatures, zero_modes


def _compress(strut, check, load, more=0):
    """Increments of the control point until the wall's force passes ``load``, or ``more``
    increments past the first departure from the axis; the driver and its rows."""
    settings = QuasistaticSettings(
        tolerance=1e-9, increment=2e-3, min_increment=1e-5, imperfection_size=0.0, stability_check=check
    )
    q = Quasistatic(strut.context(), settings, lambda z: z, strut.groups)
    rows = [q.start()]
    while rows[-1].F_wall < load and len(rows) < 500:
        rows.append(q.advance())
        if rows[-1].departed:
            rows += [q.advance() for _ in range(more)]
            break
    return q, rows


def _sideways(q) -> float:
    x = q.context.getState(getPositions=True).getPositions(asNumpy=True)._value
    return float(math.hypot(x[1, 0], x[1, 1]))


def test_the_lowest_curvature_of_the_loaded_straight_strut_is_its_closed_form():
    """4 k_b - 2 P / l, a degenerate pair (x and y), at loads below and above P_c; the Context's
    positions are left as they were."""
    strut = Strut()
    ctx = strut.context()
    free = moving_beads(ctx)
    for fraction in (0.5, 1.3):
        P = fraction * strut.critical_load()
        bar = strut.l0 - P / strut.k_bar
        x = np.array([[0, 0, 0], [0, 0, bar], [0, 0, 2 * bar]], dtype=float)
        x[:, 2] -= P / 1e5  # bead 0's hold gives way by P / k_hold
        ctx.setPositions(x)
        ctx.setParameter("wall_moving_z", x[2, 2] - P / strut.k_w)
        c = lowest_curvatures(ctx, free)
        assert c.constraints == 0  # the supports hold every translation; the beads sit on the axis
        assert c.values[0] == pytest.approx(strut.sideways_stiffness(P), rel=1e-4, abs=1e-4)
        assert c.values[1] == pytest.approx(c.values[0], rel=1e-6, abs=1e-6)
        assert abs(c.vectors[1, 2, 0]) < 1e-6 and np.hypot(*c.vectors[1, :2, 0]) > 0.99  # bead 1 sideways
        after = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
        assert np.array_equal(after, x)


def test_without_the_check_the_strut_stays_straight_past_its_critical_load():
    """The saddle the check exists for: relaxed from the axis, the straight strut is an equilibrium at
    any load."""
    strut = Strut()
    q, rows = _compress(strut, False, 1.5 * strut.critical_load())
    assert rows[-1].F_wall >= 1.5 * strut.critical_load() and _sideways(q) < 1e-12


def test_with_the_check_the_strut_buckles_at_its_critical_load():
    """Each straight state's curvature is the closed form's at its load; the strut leaves the axis at
    the first increment past the load P_u where that curvature crosses the threshold UNSTABLE (just
    past P_c), refined to min_increment, and stays off it."""
    strut = Strut()
    P_c = strut.critical_load()
    # the closed form's curvature falls by about 2 / l0 per unit of load: P_u sits UNSTABLE l0 / 2 past P_c
    P_u = brentq(lambda P: strut.sideways_stiffness(P) - UNSTABLE, P_c, 1.1 * P_c)
    assert 0 < P_u - P_c < 5e-3 * P_c
    q, rows = _compress(strut, True, 1.2 * P_c, more=30)
    k = next(i for i, r in enumerate(rows) if r.departed)
    assert sum(r.departed for r in rows) == 1
    before, at = rows[k - 1], rows[k]
    for r in rows[1:k]:  # straight, as the closed form says
        assert r.curvature == pytest.approx(strut.sideways_stiffness(r.F_wall), rel=1e-3, abs=1e-3)
        assert r.curvature >= UNSTABLE and r.F_wall < P_u
    assert at.curvature < UNSTABLE and at.dL == pytest.approx(1e-5)
    # the straight state's load at the departing increment is past P_u, the one before it is not
    straight_load = before.F_wall + (before.F_wall - rows[k - 2].F_wall) / rows[k - 1].dL * at.dL
    assert before.F_wall < P_u <= straight_load * (1 + 1e-6)
    assert P_u - before.F_wall < 2e-3 * P_c
    # off the axis from there on, further at each increment, carrying no more than P_u: the buckled
    # branch under the stiff loading spring is stable (its curvature positive)
    assert _sideways(q) > 0.05 and not any(r.event for r in rows)
    assert all(r.F_wall <= P_u * (1 + 1e-4) and r.curvature > 0 for r in rows[k + 1 :])


def _shell(platform="Reference", precision=None):
    """The 247-bead free shell pushed 0.4 sigma into its walls and relaxed to 1e-6 on Reference; a
    Context on ``platform`` at that state, and its moving beads."""
    tables = {
        "shell": {"R0": 3.0, "L0": 10.0, "t": 0.23, "excluded_volume": False},
        "walls": {"v": -0.05, "target": 0.95},
        "dynamics": {"temperature": 0.0},
        "run": {"platform": "Reference"},
    }
    built = build_system(scene_from_dict(tables))
    ctx = make_context(built)
    ctx.setParameter("wall_moving_z", built.wall_z0[1] - 0.4)
    free = moving_beads(ctx)
    relax(ctx, 1e-6, precondition=shell_preconditioner(built, ctx), free=free)
    if platform != "Reference":
        tables["run"] = {"platform": platform, "precision": precision, "forces": "custom"}
        if precision is None:
            del tables["run"]["precision"]
        other = make_context(build_system(scene_from_dict(tables)), platform=platform, precision=precision)
        other.setParameter("wall_moving_z", ctx.getParameter("wall_moving_z"))
        other.setState(ctx.getState(getPositions=True, getVelocities=True))
        ctx = other
    return built, ctx, free


DOUBLE = [(name, p) for name, p in PLATFORMS if p in (None, "double")]


@pytest.mark.parametrize("platform", DOUBLE, ids=[n if p is None else f"{n}-{p}" for n, p in DOUBLE])
def test_the_test_reads_alike_on_every_double_precision_platform(platform):
    """The same lowest Ritz value (within 1e-5) on CPU and on the GPU kernels in double precision (PoCL's
    OpenCL here) as on Reference; single and mixed precision are refused by the scene
    (tests/run/test_protocols.py), since their force differences 1e-4 sigma apart are noise."""
    name, precision = platform
    built, ref, free = _shell()
    _, ctx, _ = _shell(name, precision)
    pre = shell_preconditioner(built, ref)
    a = lowest_curvatures(ref, free, pre, block=2, iterations=40, seed=3)
    b = lowest_curvatures(ctx, free, pre, block=2, iterations=40, seed=3)
    assert a.constraints == b.constraints == 3
    assert b.lowest == pytest.approx(a.lowest, rel=1e-5)
    assert b.values == pytest.approx(a.values, rel=1e-4)  # the block's last, unconverged, is touchier


def test_on_a_shell_lobpcg_finds_the_dense_hessian_s_lowest_deformation():
    """A 247-bead free shell pushed into its walls and relaxed: the rotation about the axis and the two
    translations across it are its null directions, and the lowest Ritz values of LOBPCG in their
    complement (preconditioned, converged) are the lowest eigenvalues of the dense Hessian (built
    column by column, numpy's eigh) once its three null ones are set aside."""
    built, ctx, free = _shell()
    null, _ = zero_modes(ctx, free)
    assert null.shape[1] == 3
    c = lowest_curvatures(ctx, free, shell_preconditioner(built, ctx), block=3, iterations=300, seed=1)
    assert c.constraints == 3
    x = ctx.getState(getPositions=True).getPositions(asNumpy=True)._value
    n = len(x)
    dense = np.empty((3 * n, 3 * n))
    for j in range(3 * n):  # the same central difference, one unit vector at a time
        e = np.zeros(3 * n)
        e[j] = 1e-4
        forces = []
        for sign in (-1, 1):
            ctx.setPositions(x + sign * e.reshape(n, 3))
            forces.append(ctx.getState(getForces=True).getForces(asNumpy=True)._value.ravel())
        dense[:, j] = (forces[0] - forces[1]) / 2e-4
    values = np.linalg.eigvalsh(0.5 * (dense + dense.T))
    nulls = np.argsort(np.abs(values))[:3]
    assert np.abs(values[nulls]).max() < 1e-3 * np.abs(values).max()
    rest = np.sort(np.delete(values, nulls))
    assert c.values[:2] == pytest.approx(rest[:2], rel=1e-4, abs=1e-6)  # the block's last converges last


def test_a_warm_start_carries_the_iteration_on():
    """Started from the Ritz vectors of a short first try, a second try of the same length gets
    closer to the converged values than the first, and closer than a fresh start of the same length:
    the start is used, and it is what lets a run's tests converge along the run."""
    built, ctx, free = _shell()
    pre = shell_preconditioner(built, ctx)
    exact = lowest_curvatures(ctx, free, pre, block=2, iterations=300, seed=1).values
    first = lowest_curvatures(ctx, free, pre, block=2, iterations=4, seed=1)
    warm = lowest_curvatures(ctx, free, pre, block=2, iterations=4, seed=2, start=first.vectors)
    cold = lowest_curvatures(ctx, free, pre, block=2, iterations=4, seed=2)
    err = {
        k: float(np.abs(c.values - exact).max())
        for k, c in (("first", first), ("warm", warm), ("cold", cold))
    }
    assert err["warm"] < 0.5 * err["first"] and err["warm"] < 0.5 * err["cold"], err


def test_an_instability_that_persists_is_left_at_each_row_without_refining_again(monkeypatch):
    """Only a new instability is refined to min_increment: where the state stays unstable after the
    departure (a weak mode the relaxation cannot follow within its tolerance: made here by a test
    that reads -0.05 from the first departure on), each row departs in one try and the increments
    grow back to their largest."""
    from omm_coreshell.run import quasistatic as qs
    from omm_coreshell.run.stability import Curvatures

    real = qs.Quasistatic._curvatures

    def stuck(self, index, attempt):
        c = real(self, index, attempt)
        if self.progress.unstable:
            return Curvatures(np.array([-0.05, -0.05]), c.vectors, c.evaluations, c.constraints)
        return c

    monkeypatch.setattr(qs.Quasistatic, "_curvatures", stuck)
    strut = Strut()
    q, rows = _compress(strut, True, 1.2 * strut.critical_load(), more=25)
    k = next(i for i, r in enumerate(rows) if r.departed)
    assert rows[k].dL == pytest.approx(1e-5) and rows[k].tries > 1  # the new one, refined
    after = rows[k + 1 :]
    assert all(r.departed and r.tries == 1 for r in after)
    assert after[-1].dL == pytest.approx(q.settings.increment)


def test_a_start_or_saved_vectors_of_another_shape_are_refused():
    """Ritz vectors that are not of this system's moving beads and the test's block (another run's,
    a damaged protocol.json) are refused, never silently replaced by a random start."""
    strut = Strut()
    ctx = strut.context()
    free = moving_beads(ctx)
    with pytest.raises(ValueError, match="shape"):
        lowest_curvatures(ctx, free, start=np.zeros((5, 3, 2)))
    q = Quasistatic(ctx, QuasistaticSettings(stability_check=True), lambda z: z, strut.groups)
    with pytest.raises(ValueError, match="another run's"):
        q.load_arrays({"ritz": np.zeros((5, 3, 2))})
    q.load_arrays({"ritz": np.zeros((3, 3, 2))})  # the strut's three beads, a block of 2
