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
- every ``interval`` steps :class:`PermanentSetUpdater` reads the positions
  and, for each angle with ``|d| > d_y``, sets
  ``theta0 <- theta - sign(d) d_y`` (so ``|theta - theta0| = d_y``), through
  ``setAngleParameters`` and ``updateParametersInContext``.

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
:class:`PlasticCheckpointer` writes the set rest angles beside
``checkpoint.chk`` in ``checkpoint.rest_angles.npz`` (atomically, before the
checkpoint itself), holding the current and the previous (step, theta0)
pair.  On resume :func:`load_rest_angles` takes the pair whose step is the
checkpoint's, so a run killed between the two writes still resumes
consistently.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import openmm

from .lattice import angles_of
from ..run.reporters import Checkpointer

__all__ = ["PERMANENT_SET_INTERVAL", "REST_ANGLES_FILE", "permanent_set", "PermanentSetUpdater",
           "PlasticCheckpointer", "save_rest_angles", "load_rest_angles", "attach_to_run", "bend_force"]

#: Steps between two updates of the rest angles.
PERMANENT_SET_INTERVAL = 10
#: File beside checkpoint.chk that holds the set rest angles.
REST_ANGLES_FILE = "checkpoint.rest_angles.npz"


def permanent_set(theta: np.ndarray, theta0: np.ndarray, yield_angle: float) -> np.ndarray:
    """The rest angles after the set: ``theta0' = theta - sign(d) d_y`` where ``|d| > d_y``, else theta0.

    theta, theta0: shape=(n_angles,), radians; yield_angle d_y in radians; returns shape=(n_angles,)."""
    theta = np.asarray(theta, dtype=float)
    theta0 = np.asarray(theta0, dtype=float)
    d = theta - theta0
    over = np.abs(d) > yield_angle
    out = theta0.copy()
    out[over] = theta[over] - np.sign(d[over]) * yield_angle
    return out


def bend_force(system: openmm.System) -> tuple[int, openmm.CustomAngleForce]:
    """(index, force) of the System's bending force (the one named "bend")."""
    for i, f in enumerate(system.getForces()):
        if f.getName() == "bend":
            return i, f
    raise ValueError("the System has no force named 'bend'")


class PermanentSetUpdater:
    """Moves the rest angles of a permanent_set shell; an OpenMM reporter.

    Parameters
    ----------
    built : BuiltSystem whose scene has ``shell.plasticity = "permanent_set"``
    interval : steps between updates
    theta0 : starting rest angles, shape=(n_angles,) radians (default: the built ones)

    Attributes: ``theta0`` (the rest angles the Context holds), ``n_updates``
    (updates that changed something), ``n_set`` (angle updates in all)."""

    def __init__(self, built, interval: int = PERMANENT_SET_INTERVAL, theta0: np.ndarray | None = None):
        shell = built.scene.shell
        if shell.plasticity != "permanent_set":
            raise ValueError(f"shell.plasticity is {shell.plasticity!r}, not 'permanent_set'")
        self.interval = int(interval)
        self.triples = built.lattice.angles
        self.yield_angle = float(np.deg2rad(shell.yield_angle))
        _, self.force = bend_force(built.system)
        self.theta0 = np.array(built.rest_angles if theta0 is None else theta0, dtype=float)
        self.n_updates = 0
        self.n_set = 0

    # OpenMM's reporter protocol
    def describeNextReport(self, simulation):
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": False, "include": ["positions"]}

    def report(self, simulation, state):
        self.update(simulation.context, state.getPositions(asNumpy=True)._value)

    def update(self, context: openmm.Context, positions: np.ndarray) -> int:
        """Apply the set at ``positions`` (shape=(n_beads, 3), sigma); return how many angles moved."""
        theta = angles_of(np.asarray(positions, dtype=float), self.triples)
        new = permanent_set(theta, self.theta0, self.yield_angle)
        changed = np.flatnonzero(new != self.theta0)
        if changed.size:
            self._push(context, new, changed)
            self.n_updates += 1
            self.n_set += int(changed.size)
        return int(changed.size)

    def set_rest_angles(self, context: openmm.Context | None, theta0: np.ndarray) -> None:
        """Replace every rest angle (shape=(n_angles,), radians), in the force and in ``context``."""
        theta0 = np.asarray(theta0, dtype=float)
        if theta0.shape != self.theta0.shape:
            raise ValueError(f"expected {self.theta0.shape[0]} rest angles, got shape {theta0.shape}")
        self._push(context, theta0, np.arange(theta0.size))

    def _push(self, context, new: np.ndarray, changed: np.ndarray) -> None:
        for i in changed.tolist():
            a, b, c = self.triples[i].tolist()
            self.force.setAngleParameters(i, a, b, c, [float(new[i])])
        if context is not None:
            self.force.updateParametersInContext(context)
        self.theta0 = new.copy()

    def close(self) -> None:
        pass


def save_rest_angles(path: str | Path, step: int, theta0: np.ndarray) -> None:
    """Write (step, theta0) as the current pair of ``path``, keeping the current one as previous.

    The file is an npz with ``steps`` shape=(2,) and ``theta0`` shape=(2, n_angles), radians;
    it is written to a temporary file, then renamed."""
    path = Path(path)
    steps = [int(step), int(step)]
    arrays = [np.asarray(theta0, dtype=float)] * 2
    if path.exists():
        try:
            with np.load(path) as old:
                steps[1], arrays[1] = int(old["steps"][0]), old["theta0"][0]
        except (OSError, ValueError, KeyError):
            pass
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, steps=np.array(steps), theta0=np.stack(arrays))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_rest_angles(path: str | Path, step: int) -> np.ndarray:
    """The rest angles stored in ``path`` for ``step`` (shape=(n_angles,), radians).

    Raises FileNotFoundError or ValueError (naming the steps it holds) if it has none for that step."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no stored rest angles; a permanent_set run keeps its set "
                                "rest angles there beside checkpoint.chk")
    with np.load(path) as data:
        steps = [int(s) for s in data["steps"]]
        for k, s in enumerate(steps):
            if s == int(step):
                return np.array(data["theta0"][k])
    raise ValueError(f"{path}: holds rest angles for steps {sorted(set(steps))}, none for the "
                     f"checkpoint's step {step}")


class PlasticCheckpointer(Checkpointer):
    """A Checkpointer that also writes the updater's rest angles beside the checkpoint
    (:data:`REST_ANGLES_FILE`), before the checkpoint itself."""

    def __init__(self, path: str | Path, interval: int, updater: PermanentSetUpdater):
        super().__init__(path, interval)
        self.updater = updater
        self.rest_path = Path(path).with_name(REST_ANGLES_FILE)

    def save(self, context: openmm.Context) -> None:
        save_rest_angles(self.rest_path, context.getStepCount(), self.updater.theta0)
        super().save(context)


def attach_to_run(run) -> PermanentSetUpdater | None:
    """Wire the permanent set into a :class:`omm_coreshell.run.Run` being started (called from
    ``Run._start`` once its reporters exist).  Does nothing unless the scene asks for
    ``permanent_set``.  On resume the rest angles of the checkpoint's step are loaded into the
    Context; on a fresh start a stale rest-angle file is removed, and the run's
    ``initial_rest_angles`` (a release's) are loaded if it has them.  Appends the updater to the
    reporters and replaces ``run.checkpointer`` with a :class:`PlasticCheckpointer`."""
    if run.scene.shell.plasticity != "permanent_set":
        return None
    sim = run.simulation
    updater = PermanentSetUpdater(run.built)
    rest_path = Path(run.out) / REST_ANGLES_FILE
    if run.resume:
        updater.set_rest_angles(sim.context, load_rest_angles(rest_path, sim.currentStep))
    else:
        rest_path.unlink(missing_ok=True)
        initial = getattr(run, "initial_rest_angles", None)  # a release starts from set rest angles
        if initial is not None:
            updater.set_rest_angles(sim.context, initial)
    sim.reporters.append(updater)
    run.checkpointer = PlasticCheckpointer(run.checkpointer.path, run.checkpointer.interval, updater)
    run.plastic = updater
    return updater
