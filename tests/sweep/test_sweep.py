"""Sweeps: the sweep file, point hashing, Dask runs (local, killed and resumed, external
scheduler), the summary table and the mode map.

Every run here is a tiny shell (R0 = 3, L0 = 6: 152 beads) for a few thousand
steps on the CPU platform with one OpenMM thread (the CPU platform's results
depend on the thread count at round-off, so every sweep compared here pins it).
One LocalCluster of 2 workers serves all tests of the module.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from omm_coreshell import load_scene, replace
from omm_coreshell.model.scene import apply_changes
from omm_coreshell.sweep.collect import collect
from omm_coreshell.sweep.execute import cpu_cores, run_sweep
from omm_coreshell.sweep.modemap import (
    MODE_COLORS,
    MODE_ORDER,
    UNANALYZED,
    Cell,
    band_edges,
    mode_cells,
    plot_modemap,
)
from omm_coreshell.sweep.spec import GAP, SweepError, load_sweep, scene_hash, sweep_from_dict

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
STEPS, REPORT = 3000, 100

BASE = f"""
[base.shell]
R0 = 3.0
L0 = 6.0
t = 0.23

[base.core]
R_in = 2.0

[base.walls]
v = -0.2
target = 0.8

[base.dynamics]
seed = 1

[base.run]
platform = "CPU"
steps = {STEPS}
report_interval = {REPORT}
trajectory_interval = 500
checkpoint_interval = 500
"""
GRID = (
    BASE
    + """
[axes]
gap = [1.0, 1.5]
"dynamics.seed" = [1, 2]
"""
)
BAD = (
    BASE
    + """
[[points]]
gap = 1.0

[[points]]
"shell.t" = -1.0

[[points]]
"dynamics.dt" = 0.01
"""
)


def _files(folder: Path) -> dict:
    """name -> (mtime_ns, sha256) of every file in a folder."""
    return {
        p.name: (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", host="127.0.0.1"
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweepfile") / "grid.toml"
    path.write_text(GRID)
    return path


@pytest.fixture(scope="module")
def baseline(tmp_path_factory, client, grid_file):
    """The grid sweep run once, uninterrupted, on the shared cluster."""
    out = tmp_path_factory.mktemp("baseline")
    results = run_sweep(grid_file, out, client=client, threads_per_run=1, progress=False, log=lambda *a: None)
    return out, results, collect(out, analysis=False)


# --------------------------------------------------------------------------------------------
# The sweep file, without a cluster


def test_grid_points_and_the_gap_axis(grid_file):
    sweep = load_sweep(grid_file)
    got = [(p.params[GAP], p.params["dynamics.seed"]) for p in sweep.points]
    assert got == [(1.0, 1), (1.0, 2), (1.5, 1), (1.5, 2)]
    for p in sweep.points:
        assert p.error is None
        assert p.scene.core.R_in == pytest.approx(3.0 - p.params[GAP])
        assert p.scene.dynamics.seed == p.params["dynamics.seed"]
        assert p.scene.run.steps == STEPS
    assert len({p.name for p in sweep.points}) == 4


def test_gap_follows_R0_when_both_vary():
    d = apply_changes({"shell": {"R0": 5.0, "L0": 6.0}}, {"shell.R0": 8.0, GAP: 2.5})
    assert d["core"]["R_in"] == 5.5 and d["shell"]["R0"] == 8.0


def test_base_file_overlay_unquoted_keys_and_t_kb(tmp_path):
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "base.toml").write_text(
        "[shell]\nR0 = 3.0\nL0 = 6.0\nkb = 500.0\n[run]\nsteps = 10\n[derived]\nn_beads = 152\n"
    )
    (tmp_path / "s.toml").write_text(
        '[sweep]\nbase = "scenes/base.toml"\n[base.run]\nsteps = 20\n[axes]\nshell.t = [0.5, 1.0]\n'
    )
    sweep = load_sweep(tmp_path / "s.toml")
    assert [p.scene.shell.t for p in sweep.points] == [0.5, 1.0]
    assert all(p.scene.shell.kb is None and p.scene.run.steps == 20 for p in sweep.points)
    assert sweep.points[0].scene.shell.bending_stiffness == pytest.approx(3 * 0.25 * 2e5 / 32)


@pytest.mark.parametrize(
    "tables, key",
    [
        ({"axes": {"shell.thickness": [1.0]}}, "axes.shell.thickness"),
        ({"axes": {"gapp": [1.0]}}, "axes.gapp"),
        ({"axes": {GAP: 1.0}}, "axes.gap"),
        ({"points": [{"walls.speed": 1.0}]}, "points[0].walls.speed"),
        ({"sweep": {"bases": "x"}}, "sweep.bases"),
    ],
)
def test_bad_sweep_keys_fail_the_whole_sweep(tables, key):
    data = {"base": {"shell": {"R0": 3.0, "L0": 6.0}, "run": {"steps": 10}}, **tables}
    with pytest.raises(SweepError, match=key.replace("[", r"\[").replace("]", r"\]")):
        sweep_from_dict(data)


def test_point_hash_is_the_resolved_content(tmp_path):
    a = tmp_path / "a.toml"
    b = tmp_path / "b.toml"
    a.write_text("[shell]\nR0 = 3\nL0 = 6.0\nt = 0.23\n[run]\nsteps = 10\nplatform = 'CPU'\n")
    # the same scene: keys reordered, comments, a default spelled out, an int written as a float
    b.write_text(
        "# a comment\n[run]\nplatform = 'CPU'  # here too\nsteps = 10\n[shell]\nt = 0.23\nL0 = 6\n"
        "R0 = 3.0\nks = 200000.0\n"
    )
    sa, sb = load_scene(a), load_scene(b)
    assert scene_hash(sa) == scene_hash(sb)
    assert scene_hash(replace(sa, **{"run.threads": 2})) == scene_hash(sa)  # threads: not the point
    # a resolved scene.toml (with its comments and [derived]) hashes the same as its source
    from omm_coreshell import dump_scene

    (tmp_path / "c.toml").write_text(dump_scene(sa))
    assert scene_hash(load_scene(tmp_path / "c.toml")) == scene_hash(sa)
    changed = [
        replace(sa, **{"shell.R0": 3.0000001}),
        replace(sa, **{"run.steps": 11}),
        replace(sa, **{"dynamics.seed": 2}),
        replace(sa, **{"shell.plasticity": "softening"}),
    ]
    assert len({scene_hash(s) for s in changed} | {scene_hash(sa)}) == 5


def test_study_sweep_files():
    """The study's maps at its parameters (docs/model.md, experiment 1)."""
    folder = ROOT / "systems" / "sweeps"
    for name, t in (("modemap_thin.toml", 0.23), ("modemap_thick.toml", 2.3)):
        sweep = load_sweep(folder / name)
        assert [p.scene.gap for p in sweep.points] == pytest.approx(np.arange(1.0, 11.0))
        for p in sweep.points:
            s = p.scene
            assert (s.shell.R0, s.shell.L0, s.shell.t, s.shell.ks, s.walls.v) == (20.0, 200.0, t, 2e5, -1e-4)
    hard = load_sweep(folder / "hardness.toml")
    assert len({p.scene.shell.ks for p in hard.points}) == len(hard.points) >= 4
    for p in hard.points:
        s = p.scene
        assert (s.shell.R0, s.core.R_in, s.shell.L0, s.walls.v) == (20.0, 16.0, 200.0, -1e-4)
        # the time step is no larger a fraction of the lattice's fastest period 2 pi / sqrt(12 ks / m)
        # than the default dt = 0.0005 at ks = 2e5 (about an eighth)
        period = 2 * np.pi / np.sqrt(12 * s.shell.ks / s.dynamics.mass)
        assert s.dynamics.dt / period <= 1.01 * 0.0005 / (2 * np.pi / np.sqrt(12 * 2e5))
        # and the rows stay as far apart in L as at the default time step
        assert s.run.report_interval * s.dynamics.dt == pytest.approx(100000 * 0.0005, rel=1e-5)
    for path in folder.glob("*.toml"):
        sweep = load_sweep(path)
        assert all(p.error is None for p in sweep.points), path.name


# --------------------------------------------------------------------------------------------
# Sweeps on the shared local cluster


def test_small_sweep_runs_every_point_once(baseline, grid_file):
    out, results, summary = baseline
    sweep = load_sweep(grid_file)
    assert [r["status"] for r in results] == ["finished"] * 4
    # folders are the hashes of independently built scenes
    base = load_scene_from_tables(sweep.base)
    for r in results:
        expected = replace(
            base, **{"core.R_in": 3.0 - r["params"][GAP], "dynamics.seed": r["params"]["dynamics.seed"]}
        )
        assert r["name"] == scene_hash(expected)
        saved = load_scene(out / r["name"] / "scene.toml")
        assert saved.run.threads == 1
        assert scene_hash(saved) == r["name"]
    # one row per report: steps REPORT, 2 REPORT, ..., STEPS, each once per point
    n_rows = STEPS // REPORT
    assert len(summary) == 4 * n_rows
    assert summary["status"].eq("finished").all() and summary["error"].eq("").all()
    for name, rows in summary.groupby("point"):
        assert rows["step"].tolist() == list(range(REPORT, STEPS + 1, REPORT))
        report = pd.read_csv(out / name / "report.csv")
        np.testing.assert_array_equal(rows["E_total"].to_numpy(), report["E_total"].to_numpy())
        np.testing.assert_array_equal(rows["F_wall"].to_numpy(), report["F_wall"].to_numpy())
        # L = L0 + v t, and the parameters are the point's
        L0 = rows["L0_built"].iloc[0]
        np.testing.assert_allclose(rows["L_over_L0"], 1 + rows["v"] * rows["time"] / L0, rtol=1e-12)
        assert np.allclose(rows["gap"], rows["R0"] - rows["R_in"])
        assert rows["point"].nunique() == 1 and rows[["gap", "seed"]].drop_duplicates().shape[0] == 1
    assert sorted(summary[["gap", "seed"]].drop_duplicates().itertuples(index=False)) == [
        (1.0, 1),
        (1.0, 2),
        (1.5, 1),
        (1.5, 2),
    ]
    for col in (
        "L_over_L0",
        "E_stretch",
        "E_bend",
        "E_total",
        "F_wall",
        "modes",
        "n_sagging",
        "t",
        "ks",
        "v",
    ):
        assert col in summary.columns
    assert summary["modes"].isna().all()  # no mode analysis asked for
    on_disk = pd.read_parquet(out / "summary.parquet")
    pd.testing.assert_frame_equal(on_disk, summary)
    assert len(pd.read_csv(out / "summary.csv")) == len(summary)


def load_scene_from_tables(tables):
    from omm_coreshell import scene_from_dict

    return scene_from_dict(tables)


def test_bad_point_fails_alone(baseline, client, tmp_path):
    base_out, _, base_summary = baseline
    path = tmp_path / "bad.toml"
    path.write_text(BAD)
    results = run_sweep(
        path, tmp_path / "out", client=client, threads_per_run=1, progress=False, log=lambda *a: None
    )
    status = {tuple(r["params"].items()): r for r in results}
    good = status[((GAP, 1.0),)]
    assert good["status"] == "finished"
    invalid = status[(("shell.t", -1.0),)]
    assert invalid["status"] == "failed" and invalid["name"].startswith("invalid-")
    blowup = status[(("dynamics.dt", 0.01),)]
    assert blowup["status"] == "failed" and "blew up" in blowup["error"]
    summary = collect(tmp_path / "out", analysis=False)
    by_point = {name: rows for name, rows in summary.groupby("point")}
    assert "shell.t" in by_point[invalid["name"]]["error"].iloc[0]
    assert by_point[invalid["name"]]["t"].iloc[0] == -1.0  # the bad value, in its column
    assert "blew up" in by_point[blowup["name"]]["error"].iloc[0]
    assert (by_point[blowup["name"]]["status"] == "failed").all()
    # the good point is the baseline's (gap 1, seed 1): same folder name, same rows
    rows = by_point[good["name"]].reset_index(drop=True)
    same = base_summary[base_summary["point"] == good["name"]].reset_index(drop=True)
    assert len(same) == STEPS // REPORT
    pd.testing.assert_frame_equal(rows, same)
    # a second call leaves the finished point alone and retries the failed one
    before = _files(tmp_path / "out" / good["name"])
    again = run_sweep(
        path, tmp_path / "out", client=client, threads_per_run=1, progress=False, log=lambda *a: None
    )
    assert [r["status"] for r in again] == ["skipped", "failed", "failed"]
    assert _files(tmp_path / "out" / good["name"]) == before


def _statuses(out: Path) -> dict:
    from omm_coreshell.sweep.execute import point_status

    return {p.name: point_status(p) for p in out.iterdir() if p.is_dir()}


def _rows(folder: Path) -> int:
    path = folder / "report.csv"
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def test_killed_sweep_resumes(baseline, client, grid_file, tmp_path):
    """Kill a sweep (the command, its cluster and workers: SIGKILL to the process group) while
    one point is done and another is past its first checkpoint; run it again."""
    _, _, base_summary = baseline
    out = tmp_path / "killed"
    cmd = [
        str(BIN / "omm-coreshell"),
        "sweep",
        str(grid_file),
        "--out",
        str(out),
        "--workers",
        "1",
        "--threads-per-run",
        "1",
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, (
                "the sweep ended before it could be killed: " + proc.stderr.read().decode()
            )
            assert time.monotonic() < deadline, "no point finished in time"
            st = _statuses(out) if out.exists() else {}
            done = [n for n, s in st.items() if s == "finished"]
            busy = [n for n, s in st.items() if s == "running" and _rows(out / n) >= 8]
            if done and busy:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    time.sleep(0.2)
    st = _statuses(out)
    finished = [n for n, s in st.items() if s == "finished"]
    unfinished = [n for n, s in st.items() if s != "finished"]
    assert finished and unfinished
    kept = {n: _files(out / n) for n in finished}
    started = [n for n in unfinished if (out / n / "checkpoint.chk").exists()]
    assert started
    setup = {
        n: {k: v for k, v in _files(out / n).items() if k in ("scene.toml", "topology.pdb", "system.xml")}
        for n in started
    }

    results = run_sweep(grid_file, out, client=client, threads_per_run=1, progress=False, log=lambda *a: None)
    by_name = {r["name"]: r["status"] for r in results}
    assert all(by_name[n] == "skipped" for n in finished)
    assert all(by_name[n] == "finished" for n in unfinished)
    for n in finished:  # not rerun: every file as it was
        assert _files(out / n) == kept[n]
    for n in started:  # resumed, not started again: the files written at the start are untouched
        now = _files(out / n)
        assert {k: now[k] for k in setup[n]} == setup[n]
    pd.testing.assert_frame_equal(collect(out, analysis=False), base_summary)


def test_time_limit_stops_the_sweep_and_the_next_call_resumes(baseline, client, grid_file, tmp_path):
    """--max-hours past at once: no point runs, each is 'interrupted' and the command exits with 75
    (EX_TEMPFAIL); the same sweep again runs them all, to the uninterrupted sweep's summary.  (A point
    stopped mid-run: tests/run/test_open_anywhere.py.)"""
    from omm_coreshell.cli import main as cli

    _, _, base_summary = baseline
    out = tmp_path / "limited"
    results = run_sweep(
        grid_file, out, client=client, threads_per_run=1, progress=False, log=lambda *a: None, max_hours=1e-12
    )
    assert results and all(r["status"] == "interrupted" for r in results)
    assert not any((out / r["name"] / "error.txt").exists() for r in results)
    code = cli.main(
        cli.parse_args(["sweep", str(grid_file), "--out", str(out), "--quiet", "--max-hours", "1e-12"])
    )
    assert code == 75
    with pytest.raises(ValueError, match="max_hours must be a positive"):
        run_sweep(grid_file, out, client=client, max_hours=0, log=lambda *a: None)
    results = run_sweep(grid_file, out, client=client, threads_per_run=1, progress=False, log=lambda *a: None)
    assert all(r["status"] == "finished" for r in results)
    pd.testing.assert_frame_equal(collect(out, analysis=False), base_summary)


def test_external_scheduler_gives_the_same_summary(baseline, grid_file, tmp_path):
    from distributed import Client

    from omm_coreshell.cli import main as cli

    _, _, base_summary = baseline
    sched_file = tmp_path / "scheduler.json"
    common = dict(start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    procs = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            **common,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert procs[0].poll() is None and time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [
                    str(BIN / "dask"),
                    "worker",
                    address,
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
                **common,
            )
        )
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        auto = max(1, cpu_cores() // 2)  # 2 task slots on this host
        argv = ["sweep", str(grid_file), "--out", str(tmp_path / "ext"), "--scheduler", address, "--quiet"]
        if auto != 1:  # CPU results depend on the thread count: compare at the baseline's
            argv += ["--threads-per-run", "1"]
        assert cli.main(cli.parse_args(argv)) == 0
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    for folder in (tmp_path / "ext").iterdir():
        if folder.is_dir():
            assert load_scene(folder / "scene.toml").run.threads == 1
    assert cli.main(cli.parse_args(["collect", str(tmp_path / "ext"), "--no-modes"])) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "ext" / "summary.parquet"), base_summary)


def test_collect_joins_mode_analysis(baseline):
    """With a mode analysis, rows are its frames, joined with report.csv at the nearest step."""
    out, _, base_summary = baseline

    def fake_analyze(run_dir):
        steps = np.array([500, 1010, 1500, 2000, 2500, 3000])  # 1010: not a report step -> row 1000
        modes = ["smooth", "smooth", "diamond", "wrinkle;diamond", "diamond;wrinkle;sagging", "sagging"]
        return pd.DataFrame(
            {
                "step": steps,
                "L_over_L0": 0.0,
                "modes": modes,
                "n_sagging": [0, 0, 0, 0, 1, 2],
                "extent_diamond": steps / 3000,
            }
        )

    df = collect(out, analysis=fake_analyze, write=False)
    assert len(df) == 4 * 6
    for name, rows in df.groupby("point"):
        report = base_summary[base_summary["point"] == name].set_index("step")
        want = [500, 1000, 1500, 2000, 2500, 3000]
        np.testing.assert_array_equal(rows["E_total"], report.loc[want, "E_total"])
        np.testing.assert_array_equal(rows["L_over_L0"], report.loc[want, "L_over_L0"])  # report's, not 0
        assert rows["modes"].tolist()[2:4] == ["diamond", "wrinkle;diamond"]
        assert rows["n_sagging"].tolist() == [0, 0, 0, 0, 1, 2]
        assert "extent_diamond" in rows and list(df.columns)[-2:] == ["modes", "n_sagging"]


# --------------------------------------------------------------------------------------------
# The mode map


def _synthetic_summary():
    rows = []
    for point, gap, modes in (
        ("a", 1.0, ["smooth", "diamond;wrinkle", "wrinkle;diamond"]),
        ("b", 3.0, ["smooth", "sagging", None]),
    ):
        for x, m in zip([1.0, 0.9, 0.8], modes):
            rows.append({"point": point, "status": "finished", "gap": gap, "L_over_L0": x, "modes": m})
    return pd.DataFrame(rows)


def test_band_edges():
    np.testing.assert_allclose(band_edges([3.0, 1.0, 2.0, 1.0]), [0.5, 1.5, 2.5, 3.5])
    np.testing.assert_allclose(band_edges([1.0, 4.0], log=True), [0.5, 2.0, 8.0])
    np.testing.assert_allclose(band_edges([2.0]), [1.5, 2.5])


def test_mode_cells_split_coexisting_modes():
    cells = mode_cells(_synthetic_summary())
    # x edges of 0.8, 0.9, 1.0: 0.75, 0.85, 0.95, 1.05; y edges of gaps 1, 3: 0, 2, 4
    expected = [
        Cell(0.75, 0.95, 0.0, 1.0, "diamond", "a"),
        Cell(0.75, 0.95, 1.0, 2.0, "wrinkle", "a"),
        Cell(0.95, 1.05, 0.0, 2.0, "smooth", "a"),
        Cell(0.75, 0.85, 2.0, 4.0, UNANALYZED, "b"),
        Cell(0.85, 0.95, 2.0, 4.0, "sagging", "b"),
        Cell(0.95, 1.05, 2.0, 4.0, "smooth", "b"),
    ]
    key = lambda c: (c.point, c.x0, c.y0)  # noqa: E731
    got = sorted(cells, key=key)
    assert len(got) == len(expected)
    for g, e in zip(got, sorted(expected, key=key)):
        assert (g.mode, g.point) == (e.mode, e.point)
        np.testing.assert_allclose([g.x0, g.x1, g.y0, g.y1], [e.x0, e.x1, e.y0, e.y1], atol=1e-12)
        assert (g.band0, g.band1) == ((0.0, 2.0) if g.point == "a" else (2.0, 4.0))


def test_mode_order_is_the_analysis_order():
    modes = pytest.importorskip("omm_coreshell.analysis.modes")
    assert MODE_ORDER == tuple(modes.MODES)


def test_plot_modemap_draws_cells_and_legend():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Rectangle

    summary = _synthetic_summary()
    ax = plot_modemap(summary)
    rects = [p for p in ax.patches if isinstance(p, Rectangle)]
    cells = mode_cells(summary)
    assert len(rects) == len(cells)
    for r, c in zip(rects, cells):
        assert r.get_x() == pytest.approx(c.x0) and r.get_height() == pytest.approx(c.y1 - c.y0)
        if c.mode in MODE_COLORS:
            assert r.get_facecolor() == pytest.approx(to_rgba(MODE_COLORS[c.mode]))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["smooth", "diamond", "wrinkle", "sagging", UNANALYZED]
    assert ax.xaxis_inverted()
    plt.close(ax.figure)


def test_modemap_command_writes_png_and_svg(baseline, tmp_path):
    from omm_coreshell.cli import main as cli

    out, _, _ = baseline
    work = tmp_path / "map"
    shutil.copytree(out, work)
    with pytest.warns(UserWarning, match="no frame has modes"):
        assert (
            cli.main(
                cli.parse_args(
                    [
                        "modemap",
                        str(work),
                        "--x",
                        "L_over_L0",
                        "--y",
                        "gap",
                        "--where",
                        "seed=1",
                        "--out",
                        str(tmp_path / "m"),
                    ]
                )
            )
            == 0
        )
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "m.svg").read_bytes()[:1000]


def test_dry_run_lists_points_and_status(baseline, grid_file, tmp_path, capsys):
    from omm_coreshell.cli import main as cli

    out, results, _ = baseline
    assert cli.main(cli.parse_args(["sweep", str(grid_file), "--out", str(out), "--dry-run"])) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines] == [[r["name"], "finished"] for r in results]
    assert (
        cli.main(cli.parse_args(["sweep", str(grid_file), "--out", str(tmp_path / "new"), "--dry-run"])) == 0
    )
    assert [line.split()[1] for line in capsys.readouterr().out.splitlines()] == ["absent"] * 4
    assert not (tmp_path / "new").exists()  # nothing written


def test_hardness_map_on_a_log_axis():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = _synthetic_summary().rename(columns={"gap": "ks"})
    summary["ks"] = summary["ks"].map({1.0: 1e5, 3.0: 4e5})
    cells = mode_cells(summary, y="ks", log_y=True)
    # geometric band edges of 1e5, 4e5: 5e4, 2e5, 8e5; a split cell halves its band in log(ks)
    assert sorted({(round(c.band0), round(c.band1)) for c in cells}) == [(50000, 200000), (200000, 800000)]
    split = sorted(c.y1 for c in cells if c.point == "a" and c.mode in ("diamond", "wrinkle"))
    assert split == pytest.approx([1e5, 2e5])  # the geometric middle of 5e4 and 2e5
    ax = plot_modemap(summary, y="ks", log_y=True)
    assert ax.get_yscale() == "log"
    plt.close(ax.figure)


def test_collect_on_the_cluster_equals_collect_here(baseline, client):
    out, _, base_summary = baseline
    pd.testing.assert_frame_equal(collect(out, analysis=False, write=False, client=client), base_summary)


def test_a_running_point_no_process_holds_reads_stopped(tmp_path):
    """A point whose status.json says running but whose folder lock nobody holds (its worker was
    killed) is "stopped"; while a process holds the lock it is "running"."""
    import json

    from omm_coreshell.run.ownership import FolderLock, is_locked
    from omm_coreshell.sweep.execute import point_status

    folder = tmp_path / "p"
    with FolderLock(folder):
        (folder / "status.json").write_text(json.dumps({"status": "running", "step": 10}))
        assert is_locked(folder)
        assert point_status(folder) == "running"
    assert not is_locked(folder)
    assert point_status(folder) == "stopped"


def test_dry_run_lists_a_repeated_point_once_with_its_status(tmp_path, capsys):
    """Two points that are the same scene run once; the dry run says so for the second."""
    from omm_coreshell.cli import main as cli

    sweep = tmp_path / "dup.toml"
    sweep.write_text(
        "[base.shell]\nR0 = 4.0\nL0 = 12.0\n[base.walls]\nv = -0.05\ntarget = 0.9\n"
        '[[points]]\n"shell.t" = 0.23\n[[points]]\n"shell.t" = 0.230\n[[points]]\n"shell.t" = 0.3\n'
    )
    assert cli.main(cli.parse_args(["sweep", str(sweep), "--out", str(tmp_path / "o"), "--dry-run"])) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[1] for line in lines] == ["absent", "(the", "absent"]
    assert lines[0].split()[0] == lines[1].split()[0] != lines[2].split()[0]


def test_a_sweep_stopped_by_sigterm_says_its_running_point_was_interrupted(tmp_path):
    """SIGTERM to `omm-coreshell sweep` exits 143, and the point that was running, whose worker died
    with the cluster before its run could write its status, reads "interrupted" in its own
    status.json (it read "running" before), with its last checkpoint's step."""
    long = (
        BASE.replace("v = -0.2", "v = -0.001")
        .replace(f"steps = {STEPS}", "steps = 2000000")
        .replace("checkpoint_interval = 500", "checkpoint_interval = 2000")
    )
    path = tmp_path / "long.toml"
    path.write_text(long + '\n[[points]]\n"dynamics.seed" = 1\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "omm_coreshell", "sweep", str(path), "--out", str(out), "--workers", "1"]
    p = subprocess.Popen(cmd + ["--threads-per-run", "1", "--quiet"], start_new_session=True)
    try:
        deadline = time.time() + 180
        while time.time() < deadline:
            folders = [f for f in out.glob("*") if (f / "checkpoint.chk").exists()]
            if folders and json.loads((folders[0] / "status.json").read_text())["status"] == "running":
                break
            time.sleep(0.5)
        else:
            pytest.fail("the point never started")
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=120) == 143
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    status = json.loads((folders[0] / "status.json").read_text())
    assert status["status"] == "interrupted" and "run the same sweep command" in status["message"]
    assert status["step"] > 0 and status["step"] % 2000 == 0
    from omm_coreshell.sweep.execute import point_status

    assert point_status(folders[0]) == "interrupted"
