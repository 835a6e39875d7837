"""The runner: a scene and an output folder in; a finished, resumable run folder out.

A run folder holds

- ``scene.toml``      the scene as resolved (every default, and [derived])
- ``system.xml``      OpenMM's XmlSerializer of the System
- ``topology.pdb``    the built shell, bonds as CONECT records
- ``report.csv``      one row per report (reporters.COLUMNS)
- ``trajectory.dcd``  one frame per trajectory interval (positions in sigma)
- ``checkpoint.chk``  the last checkpoint (OpenMM binary, platform specific)
- ``status.json``     "running", "finished", "interrupted" or "failed", with the step and a message
                      (while running: the step of the last checkpoint, where a resume starts)

A run killed at any moment and started again with ``resume=True`` reloads the
checkpoint, drops the rows and frames written after it, and goes on: its
report and trajectory end up the same as an uninterrupted run's.
"""
from __future__ import annotations

import json
import os
import struct
import time as _time
from pathlib import Path

import openmm
from openmm import app, unit

from ..model.forces import BuiltSystem, build_system
from .platform import WallDriver, get_platform, kelvin, make_integrator
from .reporters import Checkpointer, ProgressBar, ReportCSV, SimulationBlowup
from ..model.scene import Scene, dump_scene, load_scene, scene_to_dict

__all__ = ["Run", "RunFolderError", "run_scene", "truncate_report", "truncate_dcd", "dcd_layout", "read_status",
           "RUN_FILES"]

RUN_FILES = ("scene.toml", "system.xml", "topology.pdb", "report.csv", "trajectory.dcd", "checkpoint.chk",
             "status.json")


class RunFolderError(RuntimeError):
    """The output folder cannot be used as asked (holds a run, or has none to resume)."""


def truncate_report(path: Path, last_step: int) -> int:
    """Keep the header and the rows of report.csv with step <= last_step; return the rows kept."""
    if not path.exists():
        return 0
    lines = path.read_text().splitlines(keepends=True)
    if not lines:
        path.unlink()
        return 0
    kept = [lines[0]]
    for line in lines[1:]:
        if not line.endswith("\n"):  # a row cut by the kill
            break
        if int(line.split(",", 1)[0]) <= last_step:
            kept.append(line)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(kept))
    os.replace(tmp, path)
    return len(kept) - 1


def dcd_layout(path: Path) -> dict | None:
    """The layout of an OpenMM DCD file: n_frames (whole frames on disk), first_step, interval,
    header and frame (bytes).  None if the file is absent or shorter than a header."""
    if not path.exists() or path.stat().st_size < 104:
        return None
    with open(path, "rb") as fh:
        head = fh.read(104)
        first_step, interval = struct.unpack("<2i", head[12:20])
        box = struct.unpack("<i", head[48:52])[0]
        fh.seek(92)
        comments = struct.unpack("<i", fh.read(4))[0]
        fh.seek(104 + comments)
        n_atoms = struct.unpack("<i", fh.read(4))[0]
    header = 104 + comments + 8
    frame = 3 * (4 * n_atoms + 8) + (56 if box else 0)
    return {"n_frames": max(0, (path.stat().st_size - header) // frame), "first_step": first_step,
            "interval": max(interval, 1), "header": header, "frame": frame}


def truncate_dcd(path: Path, n_frames: int) -> int:
    """Cut an OpenMM DCD file to its first n_frames frames, fixing the header.

    Returns the frames kept (fewer if the file holds fewer)."""
    layout = dcd_layout(path)
    if layout is None:
        if path.exists():
            path.write_bytes(b"")
        return 0
    keep = min(layout["n_frames"], n_frames)
    with open(path, "r+b") as fh:
        fh.truncate(layout["header"] + keep * layout["frame"])
        fh.seek(8)
        fh.write(struct.pack("<i", keep))
        fh.seek(20)
        fh.write(struct.pack("<i", layout["first_step"] + max(keep - 1, 0) * layout["interval"]))
    return keep


def _write_status(out: Path, status: str, step: int, message: str = "") -> None:
    tmp = out / "status.json.tmp"
    tmp.write_text(json.dumps({"status": status, "step": step, "message": message,
                               "time": _time.strftime("%Y-%m-%dT%H:%M:%S")}, indent=1))
    os.replace(tmp, out / "status.json")


def not_a_run_folder(out: str | Path, needs=("scene.toml", "report.csv", "topology.pdb", "trajectory.dcd")) -> str:
    """Why ``out`` cannot be read as a run folder ("" if it can): the files it lacks."""
    missing = [f for f in needs if not (Path(out) / f).exists()]
    return f"{out} is not a run folder (missing {', '.join(missing)})" if missing else ""


def read_status(out: str | Path) -> dict:
    """The run folder's status.json, or {"status": "absent"}."""
    path = Path(out) / "status.json"
    return json.loads(path.read_text()) if path.exists() else {"status": "absent", "step": 0, "message": ""}


def _comparable(scene: Scene) -> dict:
    d = scene_to_dict(scene)
    d.get("run", {}).pop("steps", None)
    return d


class Run:
    """One run of a scene into an output folder.

    Parameters
    ----------
    scene : Scene, or None with ``resume`` (the folder's scene.toml is used)
    out : the run folder
    resume : continue the run in ``out`` from its checkpoint
    overwrite : replace a run that ``out`` already holds
    steps : run this many steps in all (overrides the scene's target)
    platform : OpenMM platform name (overrides run.platform)
    progress : show a progress bar

    Subclasses (a release) change what is built and how a fresh run starts through the hooks
    ``_build``, ``_fresh``, ``_report`` and ``_postfix`` and the class attributes below.
    """
    #: the files a fresh run replaces
    files = RUN_FILES
    #: write a row at the first step (before any dynamics) and at the last, if it is no report step
    report_at_start = False
    report_at_end = False

    def __init__(self, scene: Scene | None, out: str | Path, *, resume: bool = False, overwrite: bool = False,
                 steps: int | None = None, platform: str | None = None, progress: bool = True):
        self.out = Path(out)
        holds_run = (self.out / "scene.toml").exists()
        if resume:
            if not holds_run or not (self.out / "checkpoint.chk").exists():
                raise RunFolderError(f"{self.out}: holds no run to resume (no scene.toml and checkpoint.chk)")
            saved = load_scene(self.out / "scene.toml")
            if scene is not None and _comparable(scene) != _comparable(saved):
                raise RunFolderError(f"{self.out}: the scene given differs from the one this run was started "
                                     "with (scene.toml); resume without a scene or with the same one")
            scene = saved
        elif holds_run and not overwrite:
            raise RunFolderError(f"{self.out}: already holds a run (scene.toml); use resume to continue it "
                                 "or overwrite to replace it")
        if scene is None:
            raise ValueError("a scene is required unless resuming")
        if platform is not None and platform != scene.run.platform:
            from ..model.scene import replace
            scene = replace(scene, **{"run.platform": platform, "run.precision": None, "run.threads": None})
        self.scene = scene
        self.resume = resume
        self.first_step = 0
        self.total_steps = steps if steps is not None else scene.n_steps
        self.progress = progress
        self.built: BuiltSystem | None = None
        self.simulation: app.Simulation | None = None

    # Hooks ---------------------------------------------------------------------------------
    def _build(self) -> BuiltSystem:
        return build_system(self.scene)

    def _fresh(self, sim: app.Simulation) -> None:
        """Write the run's description and set the initial state."""
        scene, out, built = self.scene, self.out, self.built
        (out / "scene.toml").write_text(dump_scene(scene))
        (out / "system.xml").write_text(openmm.XmlSerializer.serialize(built.system))
        with open(out / "topology.pdb", "w") as fh:
            app.PDBFile.writeFile(built.topology, built.positions * unit.nanometer, fh, keepIds=True)
        sim.context.setPositions(built.positions)
        if scene.dynamics.temperature > 0:
            sim.context.setVelocitiesToTemperature(kelvin(scene.dynamics.temperature), scene.dynamics.seed)

    def _report(self, append: bool) -> ReportCSV:
        return ReportCSV(self.out / "report.csv", self.built, self.scene.run.report_interval, append=append)

    def _postfix(self, state) -> str:
        w = self.scene.walls
        if w is None or w.v == 0:
            return ""
        return f"L/L0={1 + w.v * state.getTime()._value / self.scene.shell.length:.4f}"

    # The run -------------------------------------------------------------------------------
    def _frames_due(self, step: int) -> int:
        """Trajectory frames a run from first_step holds at ``step`` (OpenMM writes one at every
        multiple of the interval)."""
        k = self.scene.run.trajectory_interval
        return step // k - self.first_step // k

    def _start(self) -> None:
        scene, out = self.scene, self.out
        out.mkdir(parents=True, exist_ok=True)
        self.built = built = self._build()
        platform, props = get_platform(scene.run.platform, scene.run.precision, scene.run.threads)
        sim = app.Simulation(built.topology, built.system, make_integrator(scene), platform, props)
        self.simulation = sim
        if self.resume:
            with open(out / "checkpoint.chk", "rb") as fh:
                sim.context.loadCheckpoint(fh.read())
            truncate_report(out / "report.csv", sim.currentStep)
            append_dcd = truncate_dcd(out / "trajectory.dcd", self._frames_due(sim.currentStep)) > 0
        else:
            for name in self.files:
                (out / name).unlink(missing_ok=True)
            self._fresh(sim)
            append_dcd = False
        r = scene.run
        self.report = self._report(append=self.resume)
        self.checkpointer = Checkpointer(out / "checkpoint.chk", r.checkpoint_interval, on_save=self._checkpointed)
        self.bar = ProgressBar(self.total_steps, r.report_interval, sim.currentStep, self.progress, self._postfix)
        # Order matters: the report and frames read the state the last chunk ran with; the wall
        # then moves for the next chunk, and the checkpoint holds the moved wall.
        sim.reporters = [self.report, app.DCDReporter(str(out / "trajectory.dcd"), r.trajectory_interval,
                                                      append=append_dcd)]
        if "wall_moving" in built.groups and scene.walls.v != 0:
            self.driver = WallDriver.for_scene(built)
            if sim.currentStep % self.driver.interval == 0:
                self.driver.apply(sim.context, sim.integrator.getStepSize(), sim.context.getState().getTime())
            sim.reporters.append(self.driver)
        # plasticity "permanent_set" (plasticity.py): the rest-angle updater, and a checkpointer
        # that keeps the set rest angles in checkpoint.rest_angles.npz. No-op otherwise.
        from ..model.plasticity import attach_to_run
        attach_to_run(self)
        sim.reporters += [self.checkpointer, self.bar]
        if not self.resume:
            if self.report_at_start:
                self._report_now()
            self.checkpointer.save(sim.context)

    def _checkpointed(self, step: int) -> None:
        """status.json while running: the step a resume would start from."""
        _write_status(self.out, "running", step, f"last checkpoint at step {step} of {self.total_steps}")

    def _report_now(self) -> None:
        self.report.report(self.simulation, self.simulation.context.getState(
            getPositions=True, getVelocities=self.report.velocities, getEnergy=True))

    def run(self) -> Path:
        """Run to the end; return the run folder.  Raises SimulationBlowup (with the last good
        checkpoint kept) or KeyboardInterrupt (after saving a checkpoint)."""
        self._start()
        sim = self.simulation
        _write_status(self.out, "running", sim.currentStep)
        try:
            remaining = self.total_steps - sim.currentStep
            if remaining > 0:
                sim.step(remaining)
                if self.report_at_end and sim.currentStep % self.report.interval:
                    self._report_now()
        except KeyboardInterrupt:
            self._interrupted()
            raise
        except SimulationBlowup as exc:
            _write_status(self.out, "failed", exc.step, str(exc) + " (the last good checkpoint is kept)")
            raise
        except openmm.OpenMMException as exc:
            step = sim.currentStep
            blowup = SimulationBlowup(step, step * self.scene.dynamics.dt, "the integrator",
                                      f"{str(exc).splitlines()[0]}; the time step dt = {self.scene.dynamics.dt:g} "
                                      "is likely too large, or beads overlap")
            _write_status(self.out, "failed", step, str(blowup) + " (the last good checkpoint is kept)")
            raise blowup from exc
        finally:
            self._close()
        self.checkpointer.save(sim.context)
        _write_status(self.out, "finished", sim.currentStep)
        return self.out

    def _interrupted(self) -> None:
        """Checkpoint where the run stopped, if every row and frame due by then is on disk
        (a Ctrl-C can land between two reporters); otherwise keep the last checkpoint."""
        sim, r = self.simulation, self.scene.run
        step = sim.currentStep
        rows = truncate_report(self.out / "report.csv", step)
        layout = dcd_layout(self.out / "trajectory.dcd")
        frames = 0 if layout is None else layout["n_frames"]
        rows_due = step // r.report_interval - self.first_step // r.report_interval + self.report_at_start
        if rows == rows_due and frames == self._frames_due(step):
            self.checkpointer.save(sim.context)
            message = f"checkpoint at step {step}; resume with --resume"
        else:
            message = "the last periodic checkpoint is kept; resume with --resume"
        _write_status(self.out, "interrupted", step, message)

    def _close(self) -> None:
        for reporter in self.simulation.reporters:
            close = getattr(reporter, "close", None)
            if close is not None:
                close()
        # OpenMM's DCDReporter closes its file only in __del__.
        for reporter in self.simulation.reporters:
            if isinstance(reporter, app.DCDReporter):
                reporter._out.close()


def run_scene(scene: Scene | str | Path, out: str | Path, **kwargs) -> Path:
    """Run a scene (object or file) into ``out``; see :class:`Run` for the options."""
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    return Run(scene, out, **kwargs).run()
