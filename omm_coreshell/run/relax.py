"""Relaxing a Context to mechanical equilibrium: every bead's force below a tolerance.

:func:`relax` runs OpenMM's ``LocalEnergyMinimizer`` (L-BFGS, on every platform: in C++ on
Reference and CPU, on the device on CUDA, OpenCL and HIP) with a ``MinimizationReporter`` that stops
it as soon as the state meets this package's criterion, read from the gradient at each iteration:

- the largest force on any bead, max_i |F_i|, is at most ``tolerance``, and
- the net axial force on the shell, |sum_i F_iz|, is at most ``tolerance`` too.  The internal
  forces sum to zero and the core's are radial, so that sum is the two walls' imbalance,
  F_wall - F_wall_fixed: a converged state's two wall forces agree within the tolerance.

OpenMM's own criterion is weaker and is not what its documentation says: in 8.x the L-BFGS stops when
|g| / max(1, |x|) <= tolerance / max(1, rms(x)) (Reference, CPU: liblbfgs's test with epsilon
scaled by the positions' rms) or |g| <= tolerance sqrt(N) (the common GPU kernel), i.e. when the
*rms force per bead* |g| / sqrt(N) reaches the tolerance (not the rms "of all force components",
which is sqrt(3) smaller).  A state passing it can hold single beads with forces sqrt(N) times
larger.  So the minimiser is called with a tolerance far below ours and stopped by the reporter.

:func:`fire` is the FIRE minimiser (Bitzek et al. 2006, with the FIRE 2.0 corrections of Guenole et
al. 2020: the half step back on P < 0), written on the Context in numpy, for comparison; see
docs/protocols.md for the measurement that chose L-BFGS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import openmm

__all__ = ["Relaxed", "relax", "fire", "residuals", "ENERGY_RESOLUTION"]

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
    """

    converged: bool
    iterations: int
    evaluations: int
    max_force: float
    net_force: float
    energy: float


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
    return float(np.sqrt((f * f).sum(axis=1)).max()), float(abs(f[:, 2].sum()))


def _free(context: openmm.Context) -> np.ndarray:
    system = context.getSystem()
    return np.array([system.getParticleMass(i)._value > 0 for i in range(system.getNumParticles())])


class _Stop(openmm.MinimizationReporter):
    """Stops the L-BFGS at the first iterate meeting both criteria; counts the iterations."""

    def __init__(self, tolerance: float, free: np.ndarray):
        super().__init__()
        self.tolerance = tolerance
        self.free = free
        self.iterations = 0
        self.met = False

    def report(self, iteration, x, grad, args):
        self.iterations += 1
        g = np.asarray(grad).reshape(-1, 3)
        fmax, net = residuals(g, self.free)
        self.met = fmax <= self.tolerance and net <= self.tolerance
        return self.met


def _measure(context: openmm.Context, free: np.ndarray) -> tuple[float, float, float]:
    state = context.getState(getForces=True, getEnergy=True)
    fmax, net = residuals(state.getForces(asNumpy=True)._value, free)
    return fmax, net, state.getPotentialEnergy()._value


def relax(
    context: openmm.Context,
    tolerance: float,
    balance: float | None = None,
    max_evaluations: int = 100_000,
    memory: int = 10,
    max_move: float = 0.1,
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

    Returns
    -------
    Relaxed
        The state reached; ``converged`` False if the evaluations ran out or no step lowered the
        energy (the precision's floor).
    """
    free = _free(context)
    n = int(free.sum())
    balance = tolerance * math.sqrt(max(n, 1)) if balance is None else balance
    x_all = context.getState(getPositions=True).getPositions(asNumpy=True)._value.astype(float)
    evaluations = 0

    def evaluate(x):
        nonlocal evaluations
        x_all[free] = x
        context.setPositions(x_all)
        state = context.getState(getForces=True, getEnergy=True)
        evaluations += 1
        return state.getPotentialEnergy()._value, -state.getForces(asNumpy=True)._value[free]

    x = x_all[free].copy()
    e, g = evaluate(x)
    pairs: list[tuple[np.ndarray, np.ndarray, float]] = []
    iterations = 0
    fmax, net = residuals(g)
    while not (fmax <= tolerance and net <= balance) and evaluations < max_evaluations:
        d = _direction(g, pairs)
        slope = float((g * d).sum())
        if slope >= 0:  # not a descent direction: forget the curvature
            pairs.clear()
            d, slope = -g, -float((g * g).sum())
        step = min(1.0, max_move / float(np.sqrt((d * d).sum(axis=1)).max()))
        gg = float((g * g).sum())
        accepted = False
        while evaluations < max_evaluations and step > 1e-12:
            x_new = x + step * d
            e_new, g_new = evaluate(x_new)
            if e_new <= e + 1e-4 * step * slope:
                accepted = True
                break
            # below the energy's resolution (its last bits) the forces still are exact: accept a
            # step that lowers them and leaves the energy unchanged within that resolution
            if abs(e_new - e) <= ENERGY_RESOLUTION * max(abs(e), 1.0) and float((g_new * g_new).sum()) < gg:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            if pairs:  # retry from steepest descent
                pairs.clear()
                x_all[free] = x
                context.setPositions(x_all)
                continue
            x_all[free] = x  # the floor: keep the last accepted state
            context.setPositions(x_all)
            break
        s_k, y_k = x_new - x, g_new - g
        sy = float((s_k * y_k).sum())
        if sy > 1e-16 * float((y_k * y_k).sum()):
            pairs.append((s_k, y_k, 1.0 / sy))
            if len(pairs) > memory:
                pairs.pop(0)
        x, e, g = x_new, e_new, g_new
        iterations += 1
        fmax, net = residuals(g)
    return Relaxed(fmax <= tolerance and net <= balance, iterations, evaluations, fmax, net, e)


def _direction(g: np.ndarray, pairs: list) -> np.ndarray:
    """-H g by the L-BFGS two-loop recursion over ``pairs`` of (s, y, 1/(s.y))."""
    q = g.copy()
    alphas = []
    for s_k, y_k, rho in reversed(pairs):
        a = rho * float((s_k * q).sum())
        q -= a * y_k
        alphas.append(a)
    if pairs:
        s_k, y_k, rho = pairs[-1]
        q *= 1.0 / (rho * float((y_k * y_k).sum()))
    for (s_k, y_k, rho), a in zip(pairs, reversed(alphas)):
        b = rho * float((y_k * q).sum())
        q += (a - b) * s_k
    return -q


def fire(
    context: openmm.Context,
    tolerance: float,
    max_iterations: int = 100_000,
    dt: float | None = None,
    dt_max: float | None = None,
) -> Relaxed:
    """Minimise by FIRE (damped dynamics with velocity mixing), in numpy on the Context.

    Parameters
    ----------
    context : openmm.Context
        The context; its positions are replaced and its velocities zeroed at the end.
    tolerance : float
        The force tolerance, in epsilon/sigma (both criteria of :func:`relax`).
    max_iterations : int, default 100000
        Steps at most.
    dt : float, optional
        The initial step, in tau; default the integrator's step size.
    dt_max : float, optional
        The largest step; default 10 dt.

    Returns
    -------
    Relaxed
        The state reached (one force evaluation per step).
    """
    free = _free(context)
    system = context.getSystem()
    mass = np.array([system.getParticleMass(i)._value for i in range(system.getNumParticles())])
    inv_m = np.where(free, 1.0 / np.where(free, mass, 1.0), 0.0)[:, None]
    dt = context.getIntegrator().getStepSize()._value if dt is None else dt
    dt_max = 10 * dt if dt_max is None else dt_max
    alpha0, alpha, n_min, f_inc, f_dec, f_alpha = 0.1, 0.1, 5, 1.1, 0.5, 0.99
    x = context.getState(getPositions=True).getPositions(asNumpy=True)._value.copy()
    v = np.zeros_like(x)
    state = context.getState(getForces=True, getEnergy=True)
    f = state.getForces(asNumpy=True)._value * free[:, None]
    evaluations, steps_ok, it = 1, 0, 0
    fmax, net = residuals(f, free)
    while not (fmax <= tolerance and net <= tolerance) and it < max_iterations:
        it += 1
        p = float((f * v).sum())
        if p > 0:
            steps_ok += 1
            if steps_ok > n_min:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            steps_ok = 0
            dt *= f_dec
            alpha = alpha0
            x -= 0.5 * dt * v  # FIRE 2.0: back half a step
            v[:] = 0.0
        # semi-implicit Euler with the mixing of FIRE
        v += dt * f * inv_m
        fn, vn = np.linalg.norm(f), np.linalg.norm(v)
        if fn > 0:
            v = (1 - alpha) * v + alpha * vn * f / fn
        x += dt * v
        context.setPositions(x)
        state = context.getState(getForces=True, getEnergy=True)
        f = state.getForces(asNumpy=True)._value * free[:, None]
        evaluations += 1
        fmax, net = residuals(f, free)
    context.setVelocities(np.zeros_like(x))
    energy = state.getPotentialEnergy()._value
    return Relaxed(fmax <= tolerance and net <= tolerance, it, evaluations, fmax, net, energy)
