"""Relaxing a Context to mechanical equilibrium: every bead's force below a tolerance.

:func:`relax` is an L-BFGS minimiser on the host (numpy) whose forces the Context evaluates on its
platform (the compiled shell force on Reference and CPU, the device's kernels on GPU platforms).  It
stops at the first iterate where

- the largest force on any bead, max_i |F_i|, is at most ``tolerance``, and
- the net axial force on the shell, |sum_i F_iz|, is at most ``balance`` (default tolerance
  sqrt(N)).  The internal forces sum to zero and the core's are radial, so that sum is the two
  walls' imbalance, F_wall - F_wall_fixed.

Why not OpenMM's ``LocalEnergyMinimizer``: its stopping test in 8.x is on the rms force per bead, not
on the largest force, and not what its documentation says.  The Reference and CPU kernels stop when
|g| / max(1, |x|) <= tolerance / max(1, rms(x)) (liblbfgs's test, its epsilon scaled by the
positions' rms), the common GPU kernel when |g| <= tolerance sqrt(N): both when |g| / sqrt(N), the
rms force *per bead*, reaches the tolerance (the rms "of all force components" of the documentation
is sqrt(3) smaller).  A state passing it can hold a bead with a force up to sqrt(N) times the
tolerance (tests/run/test_quasistatic.py shows one).  Stopping it at our criterion needs a
``MinimizationReporter``, whose Python call copies the positions and the gradient at every
iteration (measured: about 4.5 ms an iteration at 4,400 beads, twice a force evaluation), and a
cascade of tighter tolerances without one loses the L-BFGS history at every restart.  FIRE, the
damped-dynamics minimiser of the athermal quasi-static literature, took 150 to 270 times more force
evaluations than this L-BFGS for the same criterion (scripts/bench_relax.py; docs/protocols.md).

The line search is Armijo backtracking on the energy; below the energy's resolution (a potential
summed over many terms has about 1e-12 of relative resolution left, :data:`ENERGY_RESOLUTION`) a step
is judged by the forces instead, which are still exact there: without that, a stiff system stops
at a force floor of about sqrt(2 k_max eps E) (measured: 4e-8 on the truss of the tests, 1e-3 to
6e-3 on a 4,400-bead shell) whatever the tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import openmm

__all__ = ["Relaxed", "relax", "residuals", "moving_beads", "ENERGY_RESOLUTION"]

#: The relative resolution of a potential energy summed over many terms in double precision: energy
#: changes below it are rounding, and the line search judges a step by the forces instead.
ENERGY_RESOLUTION = 1e-12


@dataclass
class Relaxed:
    """What a relaxation reached.

    Parameters
    ----------
    converged : bool
        Whether both criteria were met.
    iterations : int
        Minimiser iterations (L-BFGS) or steps (FIRE).
    evaluations : int
        Force evaluations (an L-BFGS iteration's line search takes one or more).
    max_force : float
        The largest force on a bead at the end, in epsilon/sigma.
    net_force : float
        |sum of the z forces| at the end (the walls' imbalance), in epsilon/sigma.
    energy : float
        The potential energy at the end, in epsilon.
    stopped : bool
        Whether ``stop`` ended it before convergence.
    """

    converged: bool
    iterations: int
    evaluations: int
    max_force: float
    net_force: float
    energy: float
    stopped: bool = False


def residuals(forces: np.ndarray, free: np.ndarray | None = None) -> tuple[float, float]:
    """The largest bead force and |sum of the z forces| of a force array.

    Parameters
    ----------
    forces : ndarray, shape (n, 3)
        Forces, in epsilon/sigma.
    free : ndarray of bool, optional
        The beads that move (mass > 0); default all.

    Returns
    -------
    tuple of float
        (max_i |F_i|, |sum_i F_iz|).
    """
    f = np.asarray(forces, dtype=float)
    if free is not None:
        f = f[free]
    return math.sqrt(float(np.einsum("ij,ij->i", f, f).max())), float(abs(f[:, 2].sum()))


def moving_beads(context: openmm.Context) -> np.ndarray:
    """The beads that move (mass > 0), as a boolean array over the Context's particles."""
    system = context.getSystem()
    return np.array([system.getParticleMass(i)._value > 0 for i in range(system.getNumParticles())])


def relax(
    context: openmm.Context,
    tolerance: float,
    balance: float | None = None,
    max_evaluations: int = 100_000,
    memory: int = 10,
    max_move: float = 0.1,
    extra=None,
    stop=None,
    precondition=None,
    free: np.ndarray | None = None,
) -> Relaxed:
    """Minimise the energy of ``context`` until the largest bead force is at most ``tolerance`` and
    the walls' imbalance |sum F_z| at most ``balance``, by L-BFGS.

    The L-BFGS (two-loop recursion over the last ``memory`` steps, Armijo backtracking, no bead
    moved more than ``max_move`` in one step) runs on the host in numpy; the Context evaluates the
    forces on its platform (compiled where they are), one ``getState`` per evaluation.

    Parameters
    ----------
    context : openmm.Context
        The context; its positions are replaced by the relaxed ones.
    tolerance : float
        The largest force on a bead, in epsilon/sigma.
    balance : float, optional
        The largest |sum of the z forces|, in epsilon/sigma; default ``tolerance`` sqrt(N), what N
        residuals of size ``tolerance`` and random sign add up to.
    max_evaluations : int, default 100000
        Force evaluations at most.
    memory : int, default 10
        The L-BFGS's stored pairs.
    max_move : float, default 0.1
        The largest displacement of a bead in one step, in sigma.
    extra : callable, optional
        ``extra(x) -> (energy, forces)`` of all beads' positions x (n, 3): a term added to the
        Context's energy and forces (the quasistatic protocol's friction, run/static_friction.py).
        The criteria apply to the sum, and ``Relaxed.energy`` includes it.
    stop : callable, optional
        ``stop(energy) -> bool``, asked after every iteration that has not converged: True ends the
        relaxation there (``Relaxed.stopped``).  The energy only falls from one iteration to the
        next (by Armijo's test; by at most ENERGY_RESOLUTION of it where the forces judge a step),
        so the quasistatic protocol uses it to cut short a relaxation that is certainly a snap.
    precondition : callable, optional
        ``precondition(g) -> P^-1 g`` over the free beads' (n, 3) gradient, P symmetric positive
        definite (:class:`.precondition.LatticePreconditioner` for a shell): the L-BFGS's initial
        inverse Hessian, scaled by s.y / y.P^-1 y of the newest pair, in the place of the identity
        scaled by s.y / y.y.  None: no preconditioner.
    free : ndarray of bool, optional
        :func:`moving_beads` of ``context``, where the caller holds it (reading it costs a call per
        particle: 61 ms at 43,722 beads, ten force evaluations); default read here.

    Returns
    -------
    Relaxed
        The state reached; ``converged`` False if the evaluations ran out or no step lowered the
        energy (the precision's floor).
    """
    free = moving_beads(context) if free is None else free
    n = int(free.sum())
    everyone = n == len(free)  # no fixed beads: no masked copies
    balance = tolerance * math.sqrt(max(n, 1)) if balance is None else balance
    x_all = context.getState(getPositions=True).getPositions(asNumpy=True)._value.astype(float)
    evaluations = 0

    def put(x):
        if everyone:
            x_all[...] = x
        else:
            x_all[free] = x
        context.setPositions(x_all)

    def evaluate(x):
        nonlocal evaluations
        put(x)
        state = context.getState(getForces=True, getEnergy=True)
        evaluations += 1
        e, f = state.getPotentialEnergy()._value, state.getForces(asNumpy=True)._value
        if extra is not None:
            e_extra, f_extra = extra(x_all)
            e, f = e + e_extra, f + f_extra
        g = -(f if everyone else f[free])
        return e, g

    x = x_all[free].copy()
    e, g = evaluate(x)
    # h = P^-1 g, once per accepted point: the two-loop recursion's P^-1 q and each pair's P^-1 y
    # follow from it by linearity (one solve an iteration)
    h = None if precondition is None else precondition(g)
    pairs: list[tuple[np.ndarray, np.ndarray, float, np.ndarray]] = []
    iterations = 0
    fmax, net = residuals(g)
    while not (fmax <= tolerance and net <= balance) and evaluations < max_evaluations:
        d = _direction(g, pairs, h)
        slope = _dot(g, d)
        if slope >= 0:  # not a descent direction: forget the curvature
            pairs.clear()
            d = -g if h is None else -h
            slope = _dot(g, d)
        step = min(1.0, max_move / math.sqrt(float(np.einsum("ij,ij->i", d, d).max())))
        gg = _dot(g, g)
        accepted = False
        while evaluations < max_evaluations and step > 1e-12:
            x_new = x + step * d
            e_new, g_new = evaluate(x_new)
            if e_new <= e + 1e-4 * step * slope:
                accepted = True
                break
            # below the energy's resolution (its last bits) the forces still are exact: accept a
            # step that lowers them and leaves the energy unchanged within that resolution
            if abs(e_new - e) <= ENERGY_RESOLUTION * max(abs(e), 1.0) and _dot(g_new, g_new) < gg:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            if pairs:  # retry from steepest descent
                pairs.clear()
                put(x)
                continue
            put(x)  # the floor: keep the last accepted state
            break
        s_k, y_k = x_new - x, g_new - g
        h_new = None if h is None else precondition(g_new)
        sy = _dot(s_k, y_k)
        if sy > 1e-16 * _dot(y_k, y_k):
            pairs.append((s_k, y_k, 1.0 / sy, y_k if h is None else h_new - h))
            if len(pairs) > memory:
                pairs.pop(0)
        x, e, g, h = x_new, e_new, g_new, h_new
        iterations += 1
        fmax, net = residuals(g)
        if stop is not None and not (fmax <= tolerance and net <= balance) and stop(e):
            return Relaxed(False, iterations, evaluations, fmax, net, e, stopped=True)
    return Relaxed(fmax <= tolerance and net <= balance, iterations, evaluations, fmax, net, e)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """sum(a * b) of two arrays of one shape, without a temporary.

    ``np.einsum``, not ``np.dot``: a BLAS dot runs on as many threads as the BLAS likes (a
    relaxation beside another run then took 2 to 4 times longer, measured) and sums in an order
    that depends on their number, so a resumed run would not repeat the uninterrupted one.
    """
    return float(np.einsum("i,i->", a.ravel(), b.ravel()))


def _direction(g: np.ndarray, pairs: list, h: np.ndarray | None = None) -> np.ndarray:
    """-H g by the L-BFGS two-loop recursion over ``pairs`` of (s, y, 1/(s.y), P^-1 y), the initial
    inverse Hessian gamma P^-1 with gamma = s.y / y.P^-1 y of the newest pair; ``h`` = P^-1 g (None:
    P = I, gamma = s.y / y.y).  P^-1 q, q = g - sum a_k y_k, is taken as h - sum a_k P^-1 y_k."""
    q = g.copy()
    alphas = []
    for s_k, y_k, rho, _ in reversed(pairs):
        a = rho * _dot(s_k, q)
        q -= a * y_k
        alphas.append(a)
    if h is not None:
        q = h.copy()
        for (_, _, _, z_k), a in zip(reversed(pairs), alphas):
            q -= a * z_k
    if pairs:
        s_k, y_k, rho, z_k = pairs[-1]
        q *= 1.0 / (rho * _dot(y_k, z_k))
    for (s_k, y_k, rho, _), a in zip(pairs, reversed(alphas)):
        b = rho * _dot(y_k, q)
        q += (a - b) * s_k
    q *= -1.0
    return q
