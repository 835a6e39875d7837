"""The reporters' one base class: every reporter and driver the runner lists derives from
run.reporters.Reporter, and each asks OpenMM for the next multiple of its own interval, computed
here independently of the base class."""

from types import SimpleNamespace

from openmm import app

from omm_coreshell.model.scene import scene_from_dict
from omm_coreshell.run.reporters import Reporter
from omm_coreshell.run.runner import Run

SCENE = {
    "shell": {"R0": 2.0, "L0": 6.0, "plasticity": "permanent_set"},
    "walls": {"v": -0.05, "target": 0.99, "update_interval": 7},
    "run": {"platform": "Reference", "report_interval": 20, "checkpoint_interval": 60},
}


def test_every_reporter_of_a_run_is_a_reporter_and_asks_for_its_next_multiple(tmp_path):
    run = Run(scene_from_dict(SCENE), tmp_path / "out", progress=False, max_hours=1.0)
    run._start()
    try:
        listed = run.simulation.reporters
        ours = [r for r in listed if not isinstance(r, app.DCDReporter)]
        names = sorted(type(r).__name__ for r in ours)
        assert names == sorted(
            [
                "CSVReporter",
                "WallReporter",
                "PermanentSetReporter",
                "CheckpointReporter",
                "ProgressReporter",
                "TimeLimitReporter",
            ]
        )
        assert all(isinstance(r, Reporter) for r in ours)
        for step in (0, 1, 6, 7, 19, 20, 59, 61, 1234567):
            sim = SimpleNamespace(currentStep=step)
            for r in ours:
                expected = (step // r.interval + 1) * r.interval - step
                asked = r.describeNextReport(sim)
                assert asked["steps"] == expected, (type(r).__name__, step)
                assert 1 <= asked["steps"] <= r.interval
        wants = {
            type(r).__name__: set(r.describeNextReport(SimpleNamespace(currentStep=0))["include"])
            for r in ours
        }
        assert wants["CSVReporter"] == {"positions", "velocities", "energy"}  # the blow-up check reads v
        assert wants["PermanentSetReporter"] == {"positions"}
        assert wants["WallReporter"] == set()
        intervals = {type(r).__name__: r.interval for r in ours}
        assert intervals["WallReporter"] == 7 and intervals["CSVReporter"] == 20
        assert intervals["CheckpointReporter"] == 60
    finally:
        run._close()
