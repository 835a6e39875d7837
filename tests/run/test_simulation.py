"""make_simulation: OpenMM's own Simulation follows the package runner's trajectory, to the bit on
Reference, for a permanent_set shell whose rest angles are set hundreds of times in 400 steps
(T = 0.5 with kb = 50 moves angles beyond a 3 degree yield); without the PermanentSetReporter it
would not (a plain Simulation runs the loading curve alone)."""

import mdtraj as md
import numpy as np
import pytest
import shells
from openmm import app
from shells import BASE

from omm_coreshell import (
    PermanentSetReporter,
    Run,
    WallReporter,
    make_simulation,
)

#: BASE with the permanent set, hot and short, on Reference.
SCENE_CHANGES = {
    "shell.plasticity": "permanent_set",
    "shell.yield_angle": 3.0,
    "walls.v": -0.05,
    "dynamics": {"temperature": 0.5, "dt": 0.001, "seed": 7},
    "run": {
        "platform": "Reference",
        "steps": 400,
        "report_interval": 100,
        "trajectory_interval": 100,
        "checkpoint_interval": 200,
    },
}


def _state(sim):
    st = sim.context.getState(getPositions=True, getVelocities=True)
    return st.getPositions(asNumpy=True)._value, st.getVelocities(asNumpy=True)._value


@pytest.mark.parametrize("forces", ["auto", "custom"])
def test_same_trajectory_as_the_runner(tmp_path, forces):
    scene = shells.scene(BASE, **SCENE_CHANGES, **{"run.forces": forces})
    run = Run(scene, tmp_path / "run", progress=False)
    run.run()
    assert run.plastic.n_set > 100  # the permanent set acted, many times

    sim = make_simulation(scene)
    assert [type(r) for r in sim.reporters] == [WallReporter, PermanentSetReporter]
    assert sim.built.scene == scene and sim.built.compiled == run.built.compiled
    sim.reporters.append(app.DCDReporter(str(tmp_path / "sim.dcd"), 100))
    sim.step(400)
    sim.reporters[-1]._out.close()

    x_run, v_run = _state(run.simulation)
    x_sim, v_sim = _state(sim)
    np.testing.assert_array_equal(x_sim, x_run)
    np.testing.assert_array_equal(v_sim, v_run)
    np.testing.assert_array_equal(sim.reporters[1].theta0, run.plastic.theta0)
    top = str(tmp_path / "run" / "topology.pdb")
    frames_run = md.load(str(tmp_path / "run" / "trajectory.dcd"), top=top).xyz
    frames_sim = md.load(str(tmp_path / "sim.dcd"), top=top).xyz
    assert len(frames_run) == 4
    np.testing.assert_array_equal(frames_sim, frames_run)
    wall = sim.context.getParameter("wall_moving_z")
    assert wall == run.simulation.context.getParameter("wall_moving_z")

    # without the permanent set, OpenMM's Simulation runs another model
    plain = make_simulation(scene)
    plain.reporters = [r for r in plain.reporters if not isinstance(r, PermanentSetReporter)]
    plain.step(400)
    assert np.abs(_state(plain)[0] - x_run).max() > 1e-3


def test_platform_and_scene_without_walls_or_plasticity():
    scene = shells.scene(
        BASE, **{**SCENE_CHANGES, "shell.plasticity": "softening", "walls": None, "run.platform": "CPU"}
    )
    sim = make_simulation(scene, platform="Reference")
    assert sim.context.getPlatform().getName() == "Reference" and sim.reporters == []
    np.testing.assert_array_equal(_state(sim)[0], sim.built.positions)
    with pytest.raises(ValueError, match="give its scene"):
        make_simulation(sim.built, platform="CPU")
