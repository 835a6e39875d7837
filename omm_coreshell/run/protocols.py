"""The runs of the walls.protocol keys "quasistatic" and "adaptive": the steady run's folder, rows and
resume, with the protocol's own columns (docs/protocols.md).

``Run(scene, out)`` is one of these where the scene asks for it (:meth:`.runner.Run.__new__`).

- :class:`QuasistaticRun`: one row per increment (:mod:`.quasistatic`), the first at the relaxed
  start.  A row's ``step`` is the increment's number times run.report_interval (the Context's step
  count is set to it), so rows, frames (every run.trajectory_interval "steps": every
  trajectory_interval / report_interval increments) and checkpoints fall where a steady run's do and
  the analysis reads the folder unchanged; ``time`` is (L - L0)/v, when a steady compression at
  walls.v would reach the row's L.
- :class:`AdaptiveRun`: the steady run's dynamics and rows, the wall driven by
  :class:`~.adaptive.AdaptiveWall` (its decisions at every row), until L/L0 reaches walls.target.

Both save their protocol's state beside each checkpoint (``protocol.json``, written before the
checkpoint itself and keeping the state before, like the permanent set's rest angles), so that a run
killed at any moment resumes exactly.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from openmm import app

from .adaptive import AdaptiveSettings, AdaptiveWall
from .drivers import WallReporter
from .folder import RunFolderError, atomic_write, write_status
from .precondition import shell_preconditioner
from .quasistatic import Quasistatic
from .reporters import CSVReporter
from .restart import TimeLimitReached
from .runner import PROTOCOL_RUNS, Run
from .sampling import columns_for
from .static_friction import StaticFriction

__all__ = ["PROTOCOL_FILE", "EVENTS_FILE", "ProtocolState", "QuasistaticRun", "AdaptiveRun", "MODE_CODES"]

#: The protocol's state beside each checkpoint.
PROTOCOL_FILE = "protocol.json"
#: The quasistatic run's events (snaps), one row each, rewritten after each one from protocol.json's list.
EVENTS_FILE = "events.csv"
#: report.csv's ``mode`` column of an adaptive run.
MODE_CODES = {"load": 0, "slow": 1, "hold": 2}


def _encode(a: np.ndarray) -> dict:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return {"shape": list(a.shape), "float64": base64.b64encode(a.tobytes()).decode("ascii")}


def _decode(d: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(d["float64"]), dtype=np.float64).reshape(d["shape"]).copy()


def _digest(entry: dict) -> str:
    """The SHA-256 of one state of protocol.json (its step, state and arrays, as canonical JSON)."""
    body = {k: v for k, v in entry.items() if k in ("step", "state", "arrays")}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


class ProtocolState:
    """A checkpoint's companion: the protocol driver's ``state_dict`` beside it, as JSON, with its
    arrays (``arrays()``, where it has the method: the stability test's Ritz vectors, say) in the same
    file, as base64 of their float64 bytes, so that one atomic write keeps them in step.

    Parameters
    ----------
    driver : Quasistatic or AdaptiveWall
        Has ``state_dict()`` and ``load_state_dict(data)``; optionally ``arrays()`` (a dict of
        ndarrays) and ``load_arrays(dict)``.
    """

    def __init__(self, driver):
        self.driver = driver
        self._written: str | None = None  # the text this object last wrote (the file's)

    def save_beside(self, checkpoint: Path, step: int) -> None:
        """Write the driver's state of ``step`` beside ``checkpoint`` (before the checkpoint itself),
        keeping the state the file held (the checkpoint's still on disk) as ``previous``: a run
        killed between this write and the checkpoint's resumes from the checkpoint before."""
        path = Path(checkpoint).with_name(PROTOCOL_FILE)
        data = {"step": int(step), "state": self.driver.state_dict()}
        arrays = self.driver.arrays() if hasattr(self.driver, "arrays") else {}
        if arrays:
            data["arrays"] = {name: _encode(a) for name, a in arrays.items()}
        data["sha256"] = _digest(data)
        try:  # the newest state of another step the file holds: the checkpoint's on disk
            old = json.loads(self._written if self._written is not None else path.read_text())
            kept = [e for e in (old, old.get("previous")) if isinstance(e, dict) and e.get("step") != step]
            if kept:
                data["previous"] = {k: v for k, v in kept[0].items() if k != "previous"}
        except (OSError, ValueError, TypeError, AttributeError):
            pass  # none yet (or unreadable): the new state alone
        text = json.dumps(data)
        atomic_write(path, text)
        self._written = text  # parsed at the next checkpoint instead of reading the file back

    def load_beside(self, checkpoint: Path, step: int) -> None:
        """Load the driver's state of ``step`` (the restored checkpoint's) from beside ``checkpoint``:
        the file's current state, or its previous one where the run stopped between the two writes.

        Raises
        ------
        RunFolderError
            If the file is missing, unreadable or holds neither state of that step.
        """
        path = Path(checkpoint).with_name(PROTOCOL_FILE)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise RunFolderError(f"{path}: missing; the protocol's state cannot be resumed") from None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            why = f"unreadable ({exc}); the protocol's state cannot be resumed"
            raise RunFolderError(f"{path}: {why}") from None
        entries = [data, data.get("previous")] if isinstance(data, dict) else []
        found = [e for e in entries if isinstance(e, dict) and e.get("step") == step]
        if not found:
            held = [str(e.get("step")) for e in entries if isinstance(e, dict) and "step" in e]
            holds = f"holds step {' and '.join(held)}" if held else "holds no step's state"
            raise RunFolderError(f"{path}: {holds}, the checkpoint step {step}")
        entry = found[0]
        if "sha256" in entry and entry["sha256"] != _digest(entry):  # (folders before 0.2 have none)
            raise RunFolderError(
                f"{path}: the state of step {step} does not match its checksum (the file was changed "
                "after it was written); the protocol's state cannot be resumed"
            )
        try:
            self.driver.load_state_dict(entry["state"])
        except (KeyError, TypeError, ValueError) as exc:
            why = f"a damaged state ({exc}); the protocol's state cannot be resumed"
            raise RunFolderError(f"{path}: {why}") from None
        if "arrays" in entry:
            try:
                self.driver.load_arrays({name: _decode(d) for name, d in entry["arrays"].items()})
            except (KeyError, TypeError, ValueError) as exc:
                why = f"a damaged array ({exc}); the protocol's state cannot be resumed"
                raise RunFolderError(f"{path}: {why}") from None


def _columns(built, L_now, time_now, extra: list, friction=None) -> list:
    """report.csv's columns of a steady run of ``built`` (the friction's included where it has any)
    with L, L_over_L0 (and ``time``, where ``time_now`` is given) read from the protocol, then
    ``extra``.  ``friction``: getters of W_friction and F_friction_core by name, where the protocol
    (not the integrator) computes them."""
    out = []
    for name, unit, get in columns_for(built):
        if friction and name in friction:
            get = friction[name]
        if name == "L":
            get = lambda s, b: L_now()  # noqa: E731
        elif name == "L_over_L0":
            get = lambda s, b: L_now() / b.scene.shell.length  # noqa: E731
        elif name == "time" and time_now is not None:
            get = lambda s, b: time_now()  # noqa: E731
        out.append((name, unit, get))
    return out + extra


class _ProtocolRun(Run):
    """What both protocols' runs share: the step limit (``steps`` only where given) and the target."""

    def __init__(self, scene, out, *, steps=None, **kwargs):
        super().__init__(scene, out, steps=steps, **kwargs)
        self.step_limit = steps if steps is not None else self.scene.run.steps

    def _reached(self, L: float) -> bool:
        w = self.scene.walls
        if self.step_limit is not None and self.simulation.currentStep >= self.step_limit:
            return True
        x = L / self.scene.shell.length
        return x <= w.target if w.v < 0 else x >= w.target

    def _L(self) -> float:
        raise NotImplementedError

    def _checkpoint_message(self, step: int) -> str:
        """A protocol's steps are rows, not a schedule with a known total: say how far the wall is."""
        x = self._L() / self.scene.shell.length
        return f"last checkpoint at step {step}, L/L0 = {x:.5f} (target {self.scene.walls.target:g})"

    def _fresh(self, sim) -> None:
        super()._fresh(sim)
        (self.out / PROTOCOL_FILE).unlink(missing_ok=True)
        (self.out / EVENTS_FILE).unlink(missing_ok=True)


class QuasistaticRun(_ProtocolRun):
    """A run of walls.protocol = "quasistatic" (see the module docstring).

    It checkpoints after every increment (a checkpoint costs far less than a relaxation), so an
    interrupted run keeps the last accepted increment and never a state halfway through one.
    """

    report_at_start = True

    def __init__(self, scene, out, **kwargs):
        super().__init__(scene, out, **kwargs)
        if self.step_limit is None:  # the progress bar's total: the increments at the largest size
            w = self.scene.walls
            rows = math.ceil(abs(w.target - 1.0) / w.quasistatic["increment"])
            self.total_steps = rows * self.scene.run.report_interval

    def _driver(self) -> Quasistatic:
        built, context = self.built, self.simulation.context
        return Quasistatic.for_scene(
            built,
            context,
            friction=StaticFriction.for_scene(built),
            precondition=shell_preconditioner(built, context),
        )

    def _fresh(self, sim) -> None:
        super()._fresh(sim)
        sim.context.setVelocities(0 * self.built.positions)
        self.qs = self._driver()
        self.last = self.qs.start()

    def _restore(self, sim) -> None:
        super()._restore(sim)
        self.qs = self._driver()
        ProtocolState(self.qs).load_beside(self.out / "checkpoint.chk", sim.currentStep)
        self.last = None
        if self.qs.events:  # a run killed after a checkpoint and before its events.csv
            self._write_events()

    def _report(self, append: bool) -> CSVReporter:
        length = self.built.lattice.length
        v = self.scene.walls.v

        def get(attr):
            return lambda s, b: getattr(self.last, attr)

        extra = [
            ("increment", "", lambda s, b: self.last.dL / length),
            ("evaluations", "", get("evaluations")),
            ("tries", "", get("tries")),
            ("residual_force", "epsilon/sigma", lambda s, b: self.last.relaxed.max_force),
            ("imbalance", "epsilon/sigma", lambda s, b: self.last.relaxed.net_force),
            ("converged", "", lambda s, b: int(self.last.relaxed.converged)),
            ("released", "epsilon", get("released")),
            ("event", "", lambda s, b: int(self.last.event is not None)),
        ]
        if self.scene.walls.quasistatic["stability_check"]:
            extra += [
                ("curvature", "epsilon/sigma^2", get("curvature")),
                ("departed", "", lambda s, b: int(self.last.departed)),
            ]
        friction = {
            "W_friction": lambda s, b: self.last.friction_work,
            "F_friction_core": lambda s, b: self.last.friction_core_z,
        }
        columns = _columns(self.built, lambda: self.qs.L, lambda: (self.qs.L - length) / v, extra, friction)
        return CSVReporter(
            self.out / "report.csv", self.built, self.scene.run.report_interval, append, columns
        )

    def reporters(self, append_dcd: bool) -> list:
        """The report, the trajectory, the checkpoint (with the protocol's state) and the progress bar,
        called by this run's loop (no Simulation.step)."""
        self.dcd = app.DCDReporter(
            str(self.out / "trajectory.dcd"), self.scene.run.trajectory_interval, append=append_dcd
        )
        self.checkpointer.companions.append(ProtocolState(self.qs))
        return [self.report, self.dcd, self.checkpointer, self.bar]

    def _interrupted(self, why: str = "") -> str:
        """Keep the checkpoint of the last accepted increment (a state halfway through an increment
        is no state a resume could continue exactly from)."""
        step = self.last.index * self.scene.run.report_interval if self.last else self.simulation.currentStep
        resume = self.resume_hint.format(out=self.out)
        message = f"the checkpoint of the last increment is kept; resume with {resume}"
        if why:
            message = f"{why}; {message}"
        write_status(self.out, "interrupted", step, message)
        return message

    def _L(self) -> float:
        return self.qs.L

    def _postfix(self, state) -> str:
        return f"L/L0={self.qs.L / self.built.lattice.length:.4f} events={len(self.qs.events)}"

    def _write_events(self) -> None:
        """events.csv: each event's increment, step, L/L0 and F on either side, the energy released
        and the largest jump of a bead (from the protocol's state, so it matches the checkpoint)."""
        length, interval = self.built.lattice.length, self.scene.run.report_interval
        lines = ["index,step,L_over_L0_before,L_over_L0_after,F_before,F_after,released,jump"]
        for e in self.qs.events:
            values = (e.L_before / length, e.L_after / length, e.F_before, e.F_after, e.released, e.jump)
            lines.append(f"{e.index},{e.index * interval}," + ",".join(repr(float(v)) for v in values))
        atomic_write(self.out / EVENTS_FILE, "\n".join(lines) + "\n")

    def _advance(self) -> None:
        sim, r = self.simulation, self.scene.run
        context = sim.context
        while not self._reached(self.qs.L):
            self.last = self.qs.advance()
            step = self.last.index * r.report_interval
            context.setStepCount(step)
            state = context.getState(getPositions=True, getVelocities=True, getEnergy=True)
            self.report.report(sim, state)
            if step % r.trajectory_interval == 0:
                self.dcd.report(sim, state)
            self.checkpointer.save(context)
            if self.last.event is not None:
                self._write_events()
            self.bar.report(SimpleNamespace(currentStep=step), state)
            if self.deadline is not None and time.time() > self.deadline:
                raise TimeLimitReached(step, self.max_hours)


class AdaptiveRun(_ProtocolRun):
    """A run of walls.protocol = "adaptive" (see the module docstring)."""

    def _report(self, append: bool) -> CSVReporter:
        def L_now():  # the row comes before the driver moves the wall's start on
            c, s = self.wall.control, self.wall.settings
            return self.wall.length(c.z + c.v * s.update_interval * s.dt)

        def control(attr):
            return lambda s, b: getattr(self.wall.control, attr)

        extra = [
            ("v_wall", "sigma/tau", control("v")),
            ("mode", "", lambda s, b: MODE_CODES[self.wall.control.mode]),
            ("held", "tau", control("held")),
            ("kinetic_excess", "", control("kinetic_sigmas")),
            ("imbalance", "epsilon/sigma", control("imbalance")),
        ]
        columns = _columns(self.built, L_now, None, extra)
        return CSVReporter(
            self.out / "report.csv", self.built, self.scene.run.report_interval, append, columns
        )

    def reporters(self, append_dcd: bool) -> list:
        """The steady run's reporters with the adaptive wall in the place of the steady one."""
        listed = super().reporters(append_dcd)
        sim, built, scene = self.simulation, self.built, self.scene
        d = scene.dynamics
        n = built.lattice.n_beads
        settings = AdaptiveSettings(
            v=scene.walls.v,
            update_interval=scene.walls.update_interval,
            control_interval=scene.run.report_interval,
            temperature=d.temperature,
            friction=d.friction,
            mass=n * d.mass,
            n_beads=n,
            dt=d.dt,
        )
        self.wall = AdaptiveWall(settings, built.wall_z0[1], built.wall_length, built.groups)
        state = ProtocolState(self.wall)
        if self.resume:
            state.load_beside(self.checkpointer.path, sim.currentStep)
        self.checkpointer.companions.append(state)
        self.wall.apply(sim.context)
        return [self.wall if isinstance(r, WallReporter) else r for r in listed]

    def _L(self) -> float:
        return self.wall.L

    def _postfix(self, state) -> str:
        c = self.wall.control
        return f"L/L0={self.wall.L / self.built.lattice.length:.4f} {c.mode} held={c.held:.3g}"

    def _advance(self) -> None:
        sim, r = self.simulation, self.scene.run
        while not self._reached(self.wall.L):
            sim.step(r.report_interval - sim.currentStep % r.report_interval)


PROTOCOL_RUNS.update(quasistatic=QuasistaticRun, adaptive=AdaptiveRun)
