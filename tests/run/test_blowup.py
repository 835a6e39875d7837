"""Blow-up detection from the physics (run/sampling.py, docs/reliability.md "Blow-up detection").

The bounds are checked against what they claim, independently of the package: the deepest contact
velocity Verlet follows (a plain numpy integration of a head-on collision), the lattice's
stability limit (real runs just below and above it), scenes that blow up at different moments
(the first report, a report, a checkpoint between reports, the last state), and healthy runs near
the bounds (a hot shell, a fast compression) whose observables do not move when dt is halved."""

import json
import subprocess
import sys

import numpy as np
import openmm
import pandas as pd
import pytest
from openmm import app

from omm_coreshell.model.forces import build_system
from omm_coreshell.model.scene import dump_scene, replace, scene_from_dict
from omm_coreshell.run.reporters import Reporter
from omm_coreshell.run.restart import load_state
from omm_coreshell.run.runner import Run
from omm_coreshell.run.sampling import BlowupBounds, BlowupCheck, SimulationBlowup, contact_limit, sample

# 247 beads on a core; a compression of 2,000 steps takes about a second on the CPU platform.
TINY = {
    "shell": {"R0": 3.0, "L0": 10.0, "t": 0.23},
    "core": {"R_in": 2.0},
    "walls": {"v": -0.1, "target": 0.95},
    "dynamics": {"temperature": 0.01, "dt": 5e-4, "seed": 3},
    "run": {"platform": "CPU", "report_interval": 50, "trajectory_interval": 100000},
}


def tiny(**changes):
    return replace(scene_from_dict(TINY), **changes)


def _wca(r):
    return np.where(r < 2 ** (1 / 6), 4 * (r**-12 - r**-6) + 1, 0.0)


def _wca_force(r):
    return np.where(r < 2 ** (1 / 6), 4 * (12 * r**-13 - 6 * r**-7), 0.0)


def _collision_energy_error(v_rel, dt, mu=0.5):
    """Relative energy error of a head-on WCA collision (reduced coordinate, velocity Verlet)."""
    r, v = 1.2, -v_rel
    e0 = 0.5 * mu * v * v
    a = _wca_force(r) / mu
    for _ in range(int(10 / (v_rel * dt)) + 100):
        v += 0.5 * dt * a
        r += dt * v
        a = _wca_force(r) / mu
        v += 0.5 * dt * a
        if r > 1.2 and v > 0:
            break
    return (0.5 * mu * v * v + _wca(r) - e0) / e0


@pytest.mark.parametrize("dt", [2.5e-4, 5e-4, 1e-3])
def test_contact_limit_is_where_velocity_verlet_loses_a_collision(dt):
    r_star, u_star = contact_limit(1.0, 1.0, 0.5, dt)
    h = 1e-5  # U''(r*) by a central difference: 4 mu / dt^2
    curvature = (_wca(r_star + h) - 2 * _wca(r_star) + _wca(r_star - h)) / h**2
    assert curvature == pytest.approx(4 * 0.5 / dt**2, rel=1e-4)
    assert u_star == pytest.approx(float(_wca(r_star)), rel=1e-9)
    v_star = 2 * np.sqrt(u_star)  # the relative speed whose kinetic energy mu v^2 / 2 reaches U(r*)
    # at half the limit speed the collision keeps its energy to 0.1%; at 1.5 times it, 2 times it,
    # the energy is off by 50% or more (measured: 0.97 to 34 at 1.5, 55 to 87 at 2)
    assert abs(_collision_energy_error(0.5 * v_star, dt)) < 2e-3
    assert abs(_collision_energy_error(1.5 * v_star, dt)) > 0.5
    assert abs(_collision_energy_error(2.0 * v_star, dt)) > 10


def test_the_lattice_stability_limit_is_where_real_runs_blow_up(tmp_path):
    """2/omega with omega^2 = 6 ks/m + 16 kb/(m a0^2): a run at 0.9 of it is healthy, at 1.1 it
    blows up in stretch (the scene's cause named), well before its end."""
    scene = tiny(**{"walls.target": 0.99})
    limit = 2 / np.hypot(*BlowupBounds.for_built(build_system(scene)).omega.values())
    assert 1.7e-3 < limit < 1.9e-3  # docs/performance.md measured 1.5e-3 stable, 2e-3 not (ks = 2e5)
    steps = 1500
    Run(
        replace(scene, **{"dynamics.dt": 0.9 * limit, "run.steps": steps}), tmp_path / "ok", progress=False
    ).run()
    with pytest.raises(SimulationBlowup) as err:
        Run(
            replace(scene, **{"dynamics.dt": 1.1 * limit, "run.steps": steps}),
            tmp_path / "bad",
            progress=False,
        ).run()
    assert err.value.term == "stretch" and err.value.step < steps
    assert "stability limit" in err.value.cause


def _cli_run(scene, out):
    path = out.parent / (out.name + ".toml")
    path.write_text(dump_scene(scene))
    cmd = [sys.executable, "-m", "omm_coreshell.cli.main", "run", str(path), "--out", str(out), "--quiet"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def _good(out, scene):
    """The state saved beside the checkpoint passes the bounds (positions, velocities, energies)."""
    built = build_system(scene)
    st = load_state(out / "state.xml")
    context = openmm.Context(
        built.system,
        openmm.VerletIntegrator(scene.dynamics.dt),
        openmm.Platform.getPlatformByName("Reference"),
    )
    context.setState(st)
    state = context.getState(getPositions=True, getVelocities=True, getEnergy=True)
    BlowupCheck(built).check(sample(context, built, state, int(st.getStepCount()), velocities=True))
    return int(st.getStepCount())


@pytest.mark.parametrize(
    "key, value, term",
    [("shell.t", 1e10, "bend"), ("dynamics.temperature", 1e10, "temperature")],
)
def test_scenes_that_blow_up_at_once_exit_3_failed_and_named(tmp_path, key, value, term):
    """The issue's two scenes: exit 0, "finished" and positions of 1e64 before; now the first report
    fails (no reference row to compare with), the term is named and the start's checkpoint kept."""
    scene = tiny(**{key: value})
    done = _cli_run(scene, tmp_path / "r")
    assert done.returncode == 3, done.stderr
    assert "Traceback" not in done.stderr and f"in {term}" in done.stderr
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert status["status"] == "failed" and status["step"] == 50 and f"in {term}" in status["message"]
    assert (tmp_path / "r" / "checkpoint.chk").stat().st_size > 0
    rows = pd.read_csv(tmp_path / "r" / "report.csv")
    assert len(rows) == 0  # the blown-up row is not written


class _Kick(Reporter):
    """Throws one bead at 1000 v_max at a chosen step: a blow-up at a known moment (its energy,
    about 1e10 epsilon, stays in the shell far longer than a report interval)."""

    def __init__(self, step, speed):
        super().__init__(step)
        self.at, self.speed = step, speed

    def report(self, simulation, state):
        if simulation.currentStep == self.at:
            v = simulation.context.getState(getVelocities=True).getVelocities(asNumpy=True)._value
            v[0] = [self.speed, 0.0, 0.0]
            simulation.context.setVelocities(v)


class _KickedRun(Run):
    kick_at = 0

    def reporters(self, append_dcd):
        speed = 1000 * BlowupBounds.for_built(self.built).v_max
        return [_Kick(self.kick_at, speed), *super().reporters(append_dcd)]


@pytest.mark.parametrize(
    "kick_at, steps, caught_at, kept",
    [
        # checkpoints every 75 steps, reports every 100 (the report acts first at a step with both)
        (260, 1000, 300, 225),  # the next report (300) finds it; the checkpoint of 225 is kept
        (310, 1000, 375, 300),  # a checkpoint due before the next report (375) finds it
        (930, 950, 950, 900),  # the last state (950, no report step) finds it
    ],
)
def test_a_blowup_at_any_moment_fails_with_the_last_good_checkpoint_kept(
    tmp_path, kick_at, steps, caught_at, kept
):
    scene = tiny(**{"run.steps": steps, "run.report_interval": 100, "run.checkpoint_interval": 75})
    run = _KickedRun(scene, tmp_path / "r", progress=False)
    run.kick_at = kick_at
    with pytest.raises(SimulationBlowup) as err:
        run.run()
    assert err.value.step == caught_at
    assert err.value.term in build_system(scene).groups  # named: the group nearest its bound
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert status["status"] == "failed" and status["step"] == caught_at
    assert _good(tmp_path / "r", scene) == kept
    rows = pd.read_csv(tmp_path / "r" / "report.csv")
    assert rows["step"].max() < caught_at


@pytest.mark.parametrize(
    "changes, near",
    [
        (
            {"dynamics.temperature": 40.0, "walls.target": 0.98},
            0.1,
        ),  # a hot shell (4000 times the study's T*)
        ({"walls.v": -3.0, "walls.target": 0.7}, 0.1),  # a compression 3e4 times the study's rate
    ],
)
def test_healthy_runs_near_the_bounds_are_not_flagged(tmp_path, changes, near):
    """They finish; the fastest bead comes within a factor 1/near of v_max (the bound is near real
    runs), and halving dt changes neither the mean temperature nor the largest wall force by more
    than 15%: the runs are integrated well, so the bounds must let them pass."""
    scene = tiny(**changes)
    fastest = []
    original = BlowupCheck.check

    def spy(self, s):
        fastest.append(float(np.sqrt((s.velocities**2).sum(axis=1)).max()) / self.bounds.v_max)
        return original(self, s)

    BlowupCheck.check = spy
    try:
        Run(scene, tmp_path / "a", progress=False).run()
    finally:
        BlowupCheck.check = original
    assert near < max(fastest) < 1
    half = replace(scene, **{"dynamics.dt": scene.dynamics.dt / 2, "run.report_interval": 100})
    Run(half, tmp_path / "b", progress=False).run()
    a, b = (pd.read_csv(tmp_path / x / "report.csv") for x in "ab")
    assert a["temperature"].mean() == pytest.approx(b["temperature"].mean(), rel=0.15)
    assert a["F_wall"].max() == pytest.approx(b["F_wall"].max(), rel=0.15)
    assert json.loads((tmp_path / "a" / "status.json").read_text())["status"] == "finished"


def test_openmm_simulation_with_a_csv_reporter_checks_too(tmp_path):
    """The check lives in the CSVReporter: OpenMM's own Simulation gets it too."""
    from omm_coreshell.run.reporters import CSVReporter
    from omm_coreshell.run.simulation import make_simulation

    sim = make_simulation(tiny(**{"dynamics.temperature": 1e10}))
    assert isinstance(sim, app.Simulation)
    with CSVReporter(tmp_path / "report.csv", sim.built, 50) as rep:
        sim.reporters.append(rep)
        with pytest.raises(SimulationBlowup, match="in temperature"):
            sim.step(100)
