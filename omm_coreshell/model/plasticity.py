"""History-dependent plasticity: a permanent set of the rest angle beyond yield.

Kept apart from the study's model (``plasticity = "softening"``, reversible:
kb halved beyond the yield angle, the rest angle never moves).  With
``plasticity = "permanent_set"`` every bending angle is elastic-perfectly
plastic with a moving rest angle:

- the CustomAngleForce energy (``build.bending_expression``), with
  ``d = theta - theta0`` and the yield angle ``d_y`` (radians), is
  ``E = kb (d^2/2 - max(0, |d| - d_y)^2 / 2)``: harmonic up to yield, then
  linear (``kb d_y^2/2 + kb d_y (|d| - d_y)``), so the torque is capped at
  ``kb d_y`` (epsilon/rad);
- every ``interval`` steps the run's ``PermanentSetReporter`` (run/drivers.py) reads the positions
  and, for each angle with ``|d| > d_y``, sets
  ``theta0 <- theta - sign(d) d_y`` (so ``|theta - theta0| = d_y``), through
  ``setAngleParameters`` (``setBondParameters`` for the GPU platforms' CustomCompoundBondForce,
  the compiled force's ``setRestValues`` where run.forces chose it: :func:`set_bend_rest_angles`)
  and ``updateParametersInContext``.

Because the loading curve already caps the torque at ``kb d_y``, an update
leaves every force unchanged (both sides give ``kb d_y``): only the energy
drops, by ``kb d_y (|d| - d_y) - 0``, which is the work dissipated by the
plastic flow.  The interval therefore does not change the dynamics while the
angle keeps loading; it only bounds how long an excursion beyond yield may
last (fewer than ``interval`` steps) and still be forgotten.  Unloading
follows the harmonic branch about the set rest angle, so a deformed shell
keeps a permanent set once the load is gone.  Angles are computed in numpy
double precision (atan2), theta in [0, pi] like OpenMM's.

Checkpoints: per-angle parameters are not part of an OpenMM checkpoint, so
the reporter, a companion of the run's ``CheckpointReporter``, writes the set
rest angles beside ``checkpoint.chk`` in ``checkpoint.rest_angles.npz``
(atomically, before the checkpoint itself), holding the current and the
previous (step, theta0) pair.  On resume ``run.folder.load_rest_angles`` takes
the pair whose step is the checkpoint's, so a run killed between the two
writes still resumes consistently.

This module holds the rule only (numpy); it imports nothing from the run layer.
"""

from __future__ import annotations

import numpy as np
import openmm

from . import plugin

__all__ = ["PERMANENT_SET_INTERVAL", "permanent_set", "bend_force", "set_bend_rest_angles"]

#: Steps between two updates of the rest angles.
PERMANENT_SET_INTERVAL = 10


def permanent_set(theta: np.ndarray, theta0: np.ndarray, yield_angle: float) -> np.ndarray:
    """The rest angles after the set: ``theta0' = theta - sign(d) d_y`` where ``|d| > d_y``, else theta0.

    Parameters
    ----------
    theta : ndarray, shape (n_angles,)
        The current angles, in radians.
    theta0 : ndarray, shape (n_angles,)
        The current rest angles, in radians (not modified).
    yield_angle : float
        The yield angle d_y, in radians.

    Returns
    -------
    ndarray, shape (n_angles,)
        The new rest angles, in radians.
    """
    theta = np.asarray(theta, dtype=float)
    theta0 = np.asarray(theta0, dtype=float)
    d = theta - theta0
    over = np.abs(d) > yield_angle
    out = theta0.copy()
    out[over] = theta[over] - np.sign(d[over]) * yield_angle
    return out


def bend_force(system: openmm.System) -> tuple[int, openmm.Force]:
    """(index, force) of the System's bending force, found by its name ("bend").

    Parameters
    ----------
    system : openmm.System
        The built System.

    Returns
    -------
    index : int
        The force's index in the System.
    force : openmm.Force
        A CustomAngleForce (or, on the GPU platforms, a CustomCompoundBondForce), or the compiled
        ShellForce (run.forces; returned as that class, not as the plain openmm.Force that
        System.getForce gives for it).

    Raises
    ------
    ValueError
        If the System has no force named "bend".
    """
    for i, f in enumerate(system.getForces()):
        if f.getName() == "bend":
            return i, (plugin.as_shell_force(f) if plugin.is_shell_force(f) else f)
    raise ValueError("the System has no force named 'bend'")


def set_bend_rest_angles(force: openmm.Force, triples: np.ndarray, theta0: np.ndarray, changed) -> None:
    """Write ``theta0[i]`` (radians) for every angle index ``i`` in ``changed`` into the bending force.

    The force is any kind :func:`bend_force` returns (CustomAngleForce, the GPU platforms'
    CustomCompoundBondForce, the compiled ShellForce); the compiled ShellForce takes all of
    ``theta0`` at once (``setRestValues``), whatever ``changed`` holds.  This only changes the force:
    the caller pushes it into a Context with updateParametersInContext.

    Parameters
    ----------
    force : openmm.Force
        The bending force (:func:`bend_force`).
    triples : ndarray of int, shape (n_angles, 3)
        The force's angles in order (a CustomAngleForce and the GPU platforms' CustomCompoundBondForce,
        model.forces, need them).
    theta0 : ndarray, shape (n_angles,)
        The rest angles, in radians.
    changed : array_like of int
        Indices of the angles whose rest angle changed.
    """
    if isinstance(force, openmm.CustomAngleForce):
        for i in np.asarray(changed).tolist():
            a, b, c = triples[i].tolist()
            force.setAngleParameters(i, a, b, c, [float(theta0[i])])
    elif isinstance(force, openmm.CustomCompoundBondForce):  # the GPU platforms' Custom bending
        for i in np.asarray(changed).tolist():
            force.setBondParameters(i, triples[i].tolist(), [float(theta0[i])])
    else:
        force.setRestValues(np.ascontiguousarray(theta0, dtype=np.float64))
