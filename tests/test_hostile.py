"""Hostile input: no traceback, the right exit status, nothing lost (issue 19).

The tables are in tests/hostile.py (scripts/hostile_sweep.py prints their counts).  The quick tier
runs every scene key and every numeric option with six values that cannot be meant, every garbage
file given to every subcommand that reads one, and every file of a run folder damaged five ways
before a resume; the exhaustive tier (slow) adds eight more values and the damage before analyze,
export, release and movie.  Then the guarantees one by one: signals (SIGTERM, SIGHUP, SIGINT, a
second signal, kill -9 at start-up and while checkpointing, in subprocesses), foreign folders,
symbolic links, the lock, the size checks.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import hostile as hs
import numpy as np
import pandas as pd
import pytest

from omm_coreshell import Run, RunFolderError, scene_from_dict
from omm_coreshell.run.estimate import ResourceError
from omm_coreshell.run.ownership import MARKER, FolderLock


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """A finished 200-step run (never written by the tests: they copy it)."""
    return hs.make_base_run(tmp_path_factory.mktemp("base") / "run")


def _bad(results):
    return [f"{r.case}: {r.outcome}: {r.why}" for r in results if r.outcome in ("traceback", "lost")]


# The tables ------------------------------------------------------------------------------------
def _scene_keys(tmp_path, values):
    results = []
    for key in hs.scene_keys():
        for name, value in values.items():
            r = hs.scene_key_case(hs.fresh(tmp_path, "k"), key, value)
            results.append(r)
            if name in ("nan", "inf", "text", "list", "table") and key != "run.platform":
                # never a valid value of a number (nor of a string key: text is not one of its choices)
                assert r.outcome == "refused", f"{r.case}: {r.outcome} {r.why}"
                assert key in r.err or key.split(".")[1] in r.err, f"{r.case}: the key is not named: {r.err}"
    return results


def test_every_scene_key_with_values_that_cannot_be_meant(tmp_path):
    results = _scene_keys(tmp_path, hs.QUICK_VALUES)
    assert len(results) >= 6 * 35
    assert not _bad(results), "\n".join(_bad(results))


@pytest.mark.slow
def test_every_scene_key_exhaustive(tmp_path):
    results = _scene_keys(tmp_path, hs.MORE_VALUES)
    assert not _bad(results), "\n".join(_bad(results))


def test_garbage_files_are_refused_naming_the_file(tmp_path, base):
    results = []
    for case, argv in hs.garbage_file_cases(hs.fresh(tmp_path, "g"), base):
        r = hs.judge(hs.Result(case, *hs.call(argv)))
        results.append(r)
        assert r.outcome == "refused", f"{case}: {r.outcome} {r.why}"
        if case != "release a-folder":  # a folder is a release's source: it asks for --at and --time
            assert str(argv[1]) in r.err, f"{case}: the file is not named: {r.err}"
    assert len(results) == 8 * (len(hs.GARBAGE) + 2)


def _options(tmp_path, base, values):
    scene = tmp_path / "tiny.toml"
    scene.write_text(hs.scene_text(hs.TINY))
    results = []
    for case, argv in hs.option_cases(hs.fresh(tmp_path, "opt"), scene, base, values):
        shutil.rmtree(tmp_path / "opt" / "o", ignore_errors=True)
        r = hs.judge(hs.Result(case, *hs.call(argv)))
        results.append(r)
        option = next((a for a in argv[::-1] if str(a).startswith("--") and str(a) != "--quiet"), "")
        if case.split()[-1] in ("nan", "inf", "text", "negative") and option and r.outcome != "refused":
            # a count or a positive number: refused, naming the option (--warmup 0 ... are fine)
            pytest.fail(f"{case}: {r.outcome} {r.why}")
    return results


def test_every_numeric_option_and_unmeant_outputs(tmp_path, base):
    before = {p.name: p.read_bytes() for p in base.iterdir() if p.is_file()}
    results = _options(tmp_path, base, hs.QUICK_VALUES)
    assert not _bad(results), "\n".join(_bad(results))
    named = {r.case: r for r in results}
    for case in (
        "run --out ''",
        "run --steps 1e13",
        "run --steps past L = 0",
        "release --out SRC --overwrite",
        "movie --out SRC/report.csv",
        "movie --out SRC",
        "export --out ''",
        "sweep --out ''",
        "run --resume no folder",
    ):
        assert named[case].outcome == "refused", f"{case}: {named[case].outcome} {named[case].why}"
    assert "past L = 0" in named["run --steps past L = 0"].err
    assert "replace the compression" in named["release --out SRC --overwrite"].err
    # and the files of the run folder every case was pointed at are as they were (analyze adds its own)
    assert {name: (base / name).read_bytes() for name in before} == before


@pytest.mark.slow
def test_every_numeric_option_exhaustive(tmp_path, base):
    results = _options(tmp_path, base, hs.MORE_VALUES)
    assert not _bad(results), "\n".join(_bad(results))


@pytest.mark.parametrize("name", hs.DAMAGED_FILES)
def test_resume_after_damage_refuses_or_recovers(tmp_path, base, name):
    """Each file of a finished run damaged five ways, then resumed further: refused naming what is
    lost, or continued with the rows and frames complete (a damaged checkpoint: from state.xml,
    said so)."""
    for how in hs.DAMAGES:
        r = hs.damage_case(hs.fresh(tmp_path, how), base, name, how, "resume")
        assert r.outcome in ("refused", "ok", "recovered"), f"{r.case}: {r.outcome} {r.why}"
        if name in ("report.csv", "trajectory.dcd") and how != "deleted" or name == "scene.toml":
            assert r.outcome == "refused" and (name in r.err), f"{r.case}: {r.outcome} {r.why}"
        if name == "checkpoint.chk" and how != "deleted":
            assert r.outcome == "recovered" and "from state.xml" in r.err, f"{r.case}: {r.outcome} {r.why}"
            assert "does not match its checksum" in r.err, r.err


@pytest.mark.parametrize("command", ["export", "release"])
def test_readers_after_damage(tmp_path, base, command):
    for name in ("report.csv", "trajectory.dcd", "scene.toml", "topology.pdb", "status.json"):
        for how in ("truncated", "zeroed", "garbage"):
            r = hs.damage_case(hs.fresh(tmp_path, how), base, name, how, command)
            assert r.outcome in ("refused", "ok", "recovered"), f"{r.case}: {r.outcome} {r.why}"
            if name == "scene.toml" or command == "export" and name != "status.json" and how != "truncated":
                assert r.outcome == "refused", f"{r.case}: {r.outcome} {r.why}"


@pytest.mark.slow
@pytest.mark.parametrize("command", ["analyze", "export", "release", "movie"])
def test_readers_after_damage_exhaustive(tmp_path, base, command):
    results = [
        hs.damage_case(hs.fresh(tmp_path, how), base, name, how, command)
        for name in hs.DAMAGED_FILES
        for how in hs.DAMAGES
    ]
    assert not _bad(results), "\n".join(_bad(results))


# What a run folder is ----------------------------------------------------------------------------
def tiny(**changes):
    tables = {k: dict(v) for k, v in hs.TINY.items()}
    for key, value in changes.items():
        section, name = key.split(".")
        tables[section][name] = value
    return scene_from_dict(tables)


def test_a_folder_of_other_files_is_not_written(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    with pytest.raises(RunFolderError, match="did not write"):
        Run(tiny(), mine, progress=False)
    assert (mine / "notes.txt").read_text() == "my notes" and not (mine / "report.csv").exists()
    # with overwrite it is written, and only the run's own files are there besides
    Run(tiny(), mine, overwrite=True, progress=False).run()
    assert (mine / "notes.txt").read_text() == "my notes" and (mine / MARKER).exists()
    # an empty folder is fine, and gets the marker
    (tmp_path / "empty").mkdir()
    Run(tiny(), tmp_path / "empty", progress=False).run()
    assert (tmp_path / "empty" / MARKER).read_text().startswith("omm_coreshell")


def test_no_symbolic_link_is_written_through(tmp_path):
    out = tmp_path / "r"
    Run(tiny(), out, progress=False).run()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (out / "report.csv").unlink()
    (out / "report.csv").symlink_to(victim)
    with pytest.raises(RunFolderError, match="symbolic link"):
        Run(None, out, resume=True, steps=40, progress=False)
    # a link planted at an atomic write's temporary name is removed, not written through
    (out / "report.csv").unlink()
    (out / "status.json.tmp").symlink_to(victim)
    from omm_coreshell.run.folder import write_status

    write_status(out, "finished", 20)
    assert victim.read_text() == "keep me" and not (out / "status.json.tmp").exists()


def test_two_processes_cannot_write_one_folder(tmp_path):
    out = tmp_path / "r"
    run = Run(tiny(), out, progress=False)
    code = (
        "import sys, time; from omm_coreshell.run.ownership import FolderLock; "
        f"l = FolderLock({str(out)!r}).__enter__(); print('locked', flush=True); time.sleep(30)"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunFolderError, match="another process is writing"):
            run.run()
        assert not (out / "report.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    run.run()  # the lock went with the process
    with FolderLock(out), pytest.raises(RunFolderError, match="another process"):
        with FolderLock(out):
            pass


def test_sizes_that_cannot_be_meant_are_refused_before_anything_is_built(tmp_path):
    with pytest.raises(ResourceError, match=r"beads; a run needs about .* GiB.*--allow-huge"):
        Run(tiny(**{"shell.R0": 1e5, "core.R_in": 1e5 - 1}), tmp_path / "big", progress=False)
    assert not (tmp_path / "big").exists()
    path = tmp_path / "big.toml"
    path.write_text(hs.scene_text({**hs.TINY, "shell": {"R0": 1e5, "L0": 6.0}, "core": {"R_in": 99999.0}}))
    status, _, err = hs.call(["info", path])
    assert status == 2 and "--allow-huge" in err and "GiB" in err
    with pytest.raises(ResourceError, match="past L = 0"):
        Run(tiny(), tmp_path / "far", steps=10**6, progress=False, allow_huge=True)
    with pytest.raises(ResourceError, match="allow-huge"):
        Run(tiny(**{"walls.v": 0.0}), tmp_path / "long", steps=10**13, progress=False)


def test_info_names_a_time_step_beyond_the_stability_limit(tmp_path):
    # the lattice's fastest vibration, from the bond and angle stiffness alone: omega^2 = 6 ks/m +
    # 16 kb/(m a0^2); a time step 20 times 2/omega blows up within the timing steps
    sh = tiny().shell
    limit = 2.0 / np.sqrt(6.0 * sh.ks + 16.0 * sh.bending_stiffness / sh.a0**2)
    path = tmp_path / "fast.toml"
    path.write_text(hs.scene_text({**hs.TINY, "dynamics": {"dt": float(20 * limit)}}))
    status, out, err = hs.call(["info", path, "--timed-steps", 20, "--warmup", 5])
    assert status == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "dynamics.dt" in err and f"reduce dynamics.dt below {limit:.3g}" in err
    # and half the limit times: a rate, no refusal
    path.write_text(hs.scene_text({**hs.TINY, "dynamics": {"dt": float(limit / 2)}}))
    status, out, err = hs.call(["info", path, "--timed-steps", 20, "--warmup", 5])
    assert status == 0 and "steps/s" in out, err


def test_a_resume_names_the_rows_it_would_skip(tmp_path, base):
    d = tmp_path / "run"
    shutil.copytree(base, d)
    lines = (d / "report.csv").read_text().splitlines(keepends=True)
    (d / "report.csv").write_text("".join(lines[:4] + lines[6:]))  # steps 80 and 100 lost
    before = (d / "report.csv").read_bytes()
    with pytest.raises(
        RunFolderError, match=r"report.csv lacks 2 of the 10 rows up to step 200 \(steps 80, 100\)"
    ):
        Run(None, d, resume=True, steps=260, progress=False).run()
    assert (d / "report.csv").read_bytes() == before  # nothing was changed


def test_a_run_killed_in_start_up_starts_again_without_overwrite(tmp_path, base):
    d = tmp_path / "run"
    shutil.copytree(base, d)
    for name in ("checkpoint.chk", "state.xml", "status.json", "report.csv", "trajectory.dcd"):
        (d / name).unlink()
    with pytest.raises(RunFolderError, match="stopped during its start-up"):
        Run(None, d, resume=True, progress=False)
    Run(scene_from_dict(hs.BASE_RUN), d, progress=False).run()
    assert json.loads((d / "status.json").read_text())["status"] == "finished"


# Signals (subprocesses: a signal and an exit status need a process) -----------------------------
CLI = [sys.executable, "-m", "omm_coreshell.cli.main"]


def _long_scene(tmp_path, **run) -> Path:
    tables = {k: dict(v) for k, v in hs.TINY.items()}
    tables["run"].update(
        {"steps": 4000, "report_interval": 20, "trajectory_interval": 40, "checkpoint_interval": 200}
    )
    tables["run"].update(run)
    path = tmp_path / "long.toml"
    path.write_text(hs.scene_text(tables))
    return path


def _start(scene, out, rows=10):
    proc = subprocess.Popen(
        CLI + ["run", str(scene), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    report, deadline = out / "report.csv", time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        if report.exists() and len(report.read_text().splitlines()) > rows:
            break
        time.sleep(0.01)
    assert proc.poll() is None, f"the run ended early: {proc.communicate()[1]}"
    return proc


def _resume_equals_straight(tmp_path, scene, out):
    done = subprocess.run(
        CLI + ["run", "--out", str(out), "--resume", "--quiet"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    straight = tmp_path / "straight"
    if not straight.exists():
        subprocess.run(
            CLI + ["run", str(scene), "--out", str(straight), "--quiet"], check=True, capture_output=True
        )
    a, b = pd.read_csv(straight / "report.csv"), pd.read_csv(out / "report.csv")
    assert list(a.step) == list(b.step)
    assert np.abs(a.values - b.values).max() < 1e-9


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_stops_a_run_as_ctrl_c_does(tmp_path, sig):
    scene = _long_scene(tmp_path)
    out = tmp_path / "stopped"
    proc = _start(scene, out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert f"stopped by {signal.Signals(sig).name}" in err and "--resume" in err
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted" and signal.Signals(sig).name in status["message"]
    _resume_equals_straight(tmp_path, scene, out)


def test_a_second_signal_during_the_stop_loses_nothing(tmp_path):
    scene = _long_scene(tmp_path, checkpoint_interval=20)
    out = tmp_path / "stopped"
    proc = _start(scene, out)
    proc.send_signal(signal.SIGTERM)
    for _ in range(20):  # and more while it checkpoints and writes status.json
        time.sleep(0.002)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # the first signal handled sets the status: Python handles pending signals in number order, so
    # a SIGINT that arrives while SIGTERM waits for the step to return comes first
    assert proc.returncode in (128 + signal.SIGTERM, 128 + signal.SIGINT), err
    assert "Traceback" not in err and err.count("stopped by") == 1
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
    _resume_equals_straight(tmp_path, scene, out)


def test_kill_9_while_checkpointing_then_resume(tmp_path):
    """A checkpoint at every row: a kill -9 lands in a checkpoint's writes often; whatever it cut,
    the resume continues from a whole checkpoint and ends as a straight run."""
    scene = _long_scene(tmp_path, checkpoint_interval=20)
    out = tmp_path / "killed"
    proc = _start(scene, out, rows=30)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert json.loads((out / "status.json").read_text())["status"] == "running"
    _resume_equals_straight(tmp_path, scene, out)


def test_kill_9_in_start_up_then_run_again(tmp_path):
    scene = _long_scene(tmp_path)
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        CLI + ["run", str(scene), "--out", str(out), "--quiet"], stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 60
    while not (out / MARKER).exists() and time.time() < deadline:
        time.sleep(0.001)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if (out / "checkpoint.chk").exists():  # it got that far: a resume
        _resume_equals_straight(tmp_path, scene, out)
    else:  # nothing to resume: the same command starts it again, no --overwrite needed
        again = subprocess.run(
            CLI + ["run", str(scene), "--out", str(out), "--quiet"], capture_output=True, text=True
        )
        assert again.returncode == 0, again.stderr


def test_no_traceback_without_debug_and_one_with_it(tmp_path, monkeypatch):
    """An unexpected error is one line and exit 70; --debug shows its traceback.  A disk that is
    full, or a folder without permission, is an expected one (exit 2, the file named)."""
    import errno

    import omm_coreshell.run.runner as runner

    def broken(self):
        raise ZeroDivisionError("a bug")

    scene = tmp_path / "s.toml"
    scene.write_text(hs.scene_text(hs.TINY))
    monkeypatch.setattr(runner.Run, "_run", broken)
    status, _, err = hs.call(["run", scene, "--out", tmp_path / "a"])
    assert status == 70 and "internal error: ZeroDivisionError: a bug" in err and "Traceback" not in err
    status, _, err = hs.call(["--debug", "run", scene, "--out", tmp_path / "b"])
    assert status == 70 and "Traceback" in err
    for code, text in ((errno.ENOSPC, "the disk is full"), (errno.EACCES, "Permission denied")):

        def fails(self, code=code):
            raise OSError(code, os.strerror(code), str(self.out / "report.csv"))

        monkeypatch.setattr(runner.Run, "_run", fails)
        status, _, err = hs.call(["run", scene, "--out", tmp_path / f"c{code}"])
        assert status == 2 and "report.csv" in err and os.strerror(code) in err and "Traceback" not in err
        assert text in err or code != errno.ENOSPC
