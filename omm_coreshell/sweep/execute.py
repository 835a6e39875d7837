"""Parameter sweeps: many run folders from one sweep file, run on Dask.

A sweep file (TOML) names a base scene and the axes to vary::

    [sweep]
    base = "../demo.toml"      # a scene file, relative to this file (optional)

    [base.run]                 # tables merged over the base file (or the whole
    steps = 20000              # base scene, inline, when there is no base file)

    [axes]                     # a grid: every combination of the values
    gap = [1.0, 2.0, 4.0]      # derived axis: core.R_in = shell.R0 - gap
    "shell.t" = [0.23, 2.3]    # any dotted scene key

    [[points]]                 # explicit points, run as well as the grid
    gap = 3.0
    "dynamics.seed" = 2

An axis is any dotted key of a scene (``core.R_in``, ``shell.t``,
``shell.ks``, ``walls.v``, ``shell.L0``, ``shell.plasticity``,
``dynamics.temperature``, ``dynamics.seed``, ...) or ``gap``, which sets
``core.R_in = shell.R0 - gap`` (after the other keys of the point, so a point
may vary R0 and gap together).  Unquoted dotted keys (``shell.t = [...]``)
work too.  A key that is no scene key fails the whole sweep at once; a bad
*value* (one that makes an invalid scene) fails its point alone.

Each point is a run folder ``DIR/<hash>`` named by :func:`scene_hash`, the
first 12 hex digits of the SHA-256 of the point's resolved scene (the content
of :func:`~omm_coreshell.scene.dump_scene`, read back and written canonically;
comments, ``[derived]`` and ``run.threads`` left out).  The same point is never
run twice, a changed point never takes an old folder.  Beside the run files
(see :mod:`omm_coreshell.run`) a point folder holds ``point.json`` (its axis
values) and, if it failed, ``error.txt`` (the error's first line, then the
traceback).  A point whose values make no valid scene gets a folder
``invalid-<hash>`` holding only those two files.

Points run with dask.distributed (:func:`run_sweep`): by default on a
LocalCluster in this process, one run per worker and ``run.threads`` set so
that the runs together use each core once; or on any existing cluster
(``scheduler=ADDRESS`` or a scheduler file, or ``client=``), e.g. one that
dask-jobqueue started on SLURM or PBS (docs/sweeps.md).  A restarted sweep
skips finished points, resumes unfinished ones from their checkpoints
(``Run(None, dir, resume=True)``), and retries failed ones.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import os
import sys
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

# _SECTIONS: the scene's tables and their classes, so that a table added to scenes is an axis at once
from ..model.scene import _SECTIONS, Scene, SceneError, dump_scene, read_toml, replace, scene_from_dict, scene_to_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["SweepError", "Sweep", "Point", "load_sweep", "sweep_from_dict", "scene_hash", "canonical_scene",
           "point_status", "run_point", "run_sweep", "dask_client", "cpu_cores", "GAP", "POINT_FILE", "ERROR_FILE"]

#: The derived axis: core.R_in = shell.R0 - gap.
GAP = "gap"
POINT_FILE = "point.json"
ERROR_FILE = "error.txt"
LOCK_FILE = ".lock"
#: Scene keys that do not change what a point computes and so stay out of its hash.
UNHASHED = (("run", "threads"),)


class SweepError(ValueError):
    """A sweep file is malformed: an unknown key, an axis that is not a list, no base scene."""


# ---------------------------------------------------------------------------------------------
# The sweep file

@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    params: the point's axis values as given (dotted key or ``gap`` -> value);
    scene: the resolved Scene, or None when the values make no valid scene;
    name: the run folder's name (:func:`scene_hash`, or ``invalid-<hash>``);
    error: the SceneError's message when ``scene`` is None; tables: the scene's tables
    before validation (:func:`point_tables`)."""
    params: dict
    scene: Scene | None
    name: str
    error: str | None = None
    tables: dict | None = None


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base scene as tables, the grid axes, the explicit
    points, and every point resolved (grid first, in file order, then the list)."""
    base: dict
    axes: dict
    extra_points: list
    points: list = field(default_factory=list)
    text: str = ""
    path: Path | None = None


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """{"shell": {"t": x}, "gap": y} -> {"shell.t": x, "gap": y} (unquoted dotted TOML keys)."""
    out = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            for sub, v in _flatten(value, where).items():
                out[f"{key}.{sub}"] = v
        else:
            out[key] = value
    return out


def _check_key(key: str, where: str) -> None:
    if key == GAP:
        return
    section, _, name = key.partition(".")
    if section not in _SECTIONS or not name:
        raise SweepError(f"{where}.{key}: not a scene key; an axis is 'gap' or a dotted key "
                         f"'<table>.<key>' with <table> one of {', '.join(_SECTIONS)}")
    known = {f.name for f in dataclasses.fields(_SECTIONS[section])}
    if name not in known:
        raise SweepError(f"{where}.{key}: unknown key; the [{section}] keys are {', '.join(sorted(known))}")


def _merge(base: dict, over: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(base)
    for section, table in over.items():
        if not isinstance(table, Mapping):
            raise SweepError(f"base.{section}: expected a table, got {table!r}")
        out.setdefault(section, {}).update(copy.deepcopy(dict(table)))
        if section == "shell":  # t and kb exclude each other: the table given wins
            if "t" in table and "kb" not in table:
                out["shell"].pop("kb", None)
            elif "kb" in table and "t" not in table:
                out["shell"].pop("t", None)
    return out


def point_tables(base: Mapping[str, Any], params: Mapping[str, Any]) -> dict:
    """The scene tables of a point: ``base`` with the dotted keys of ``params`` set,
    then ``core.R_in = shell.R0 - gap`` if ``params`` has ``gap``.  Setting
    ``shell.t`` removes ``shell.kb`` and the other way round."""
    d = copy.deepcopy(dict(base))
    for key, value in params.items():
        if key == GAP:
            continue
        section, name = key.split(".", 1)
        d.setdefault(section, {})[name] = value
        if section == "shell" and name in ("t", "kb"):
            d["shell"].pop("kb" if name == "t" else "t", None)
    if GAP in params:
        gap = params[GAP]
        r0 = d.get("shell", {}).get("R0")
        if isinstance(gap, bool) or not isinstance(gap, (int, float)):
            raise SceneError(f"gap: expected a number, got {gap!r}")
        if isinstance(r0, bool) or not isinstance(r0, (int, float)):
            raise SceneError("gap: needs a numeric shell.R0 to set core.R_in = shell.R0 - gap")
        d.setdefault("core", {})["R_in"] = float(r0) - float(gap)
    return d


def canonical_scene(scene: Scene) -> str:
    """The content of ``dump_scene(scene)`` as canonical JSON (sorted keys, no comments),
    without ``[derived]`` (it follows from the rest) and the keys of :data:`UNHASHED`."""
    data = tomllib.loads(dump_scene(scene))
    data.pop("derived", None)
    for section, key in UNHASHED:
        data.get(section, {}).pop(key, None)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def scene_hash(scene: Scene, n: int = 12) -> str:
    """First ``n`` hex digits of SHA-256(:func:`canonical_scene`): a point's folder name."""
    return hashlib.sha256(canonical_scene(scene).encode()).hexdigest()[:n]


def _resolve(base: dict, params: dict) -> Point:
    tables = None
    try:
        tables = point_tables(base, params)
        scene = scene_from_dict(tables)
    except SceneError as exc:
        raw = json.dumps({"base": base, "params": params}, sort_keys=True, default=repr)
        name = "invalid-" + hashlib.sha256(raw.encode()).hexdigest()[:12]
        return Point(params=params, scene=None, name=name, error=f"SceneError: {exc}", tables=tables)
    return Point(params=params, scene=scene, name=scene_hash(scene), tables=tables)


def sweep_from_dict(data: Mapping[str, Any], root: str | Path = ".", text: str = "",
                    path: Path | None = None) -> Sweep:
    """Parse the tables of a sweep file; ``root`` is where a relative ``sweep.base`` is found."""
    unknown = set(data) - {"sweep", "base", "axes", "points"}
    if unknown:
        raise SweepError(f"unknown table(s) {', '.join(sorted(map(repr, unknown)))}; "
                         "a sweep file has [sweep], [base], [axes] and [[points]]")
    head = data.get("sweep", {})
    bad = set(head) - {"base", "description"}
    if bad:
        raise SweepError(f"sweep.{sorted(bad)[0]}: unknown key; the [sweep] keys are base, description")
    base: dict = {}
    if "base" in head:
        base_path = Path(root) / head["base"]
        try:
            base = read_toml(base_path)
        except SceneError as exc:
            raise SweepError(f"sweep.base: {exc}") from None
        base.pop("derived", None)  # a run's scene.toml may serve as a base
    base = _merge(base, data.get("base", {}))
    base.pop("derived", None)
    if "shell" not in base:
        raise SweepError("base: no [shell] table; give sweep.base = 'scene.toml' or an inline [base.shell]")

    axes = _flatten(data.get("axes", {}), "axes")
    for key, values in axes.items():
        _check_key(key, "axes")
        if not isinstance(values, list) or not values:
            raise SweepError(f"axes.{key}: expected a non-empty list of values, got {values!r}")
    extra = []
    raw_points = data.get("points", [])
    if not isinstance(raw_points, list):
        raise SweepError("points: expected an array of tables ([[points]])")
    for i, p in enumerate(raw_points):
        if not isinstance(p, Mapping):
            raise SweepError(f"points[{i}]: expected a table, got {p!r}")
        flat = _flatten(p, f"points[{i}]")
        for key in flat:
            _check_key(key, f"points[{i}]")
        extra.append(flat)

    grid = []
    if axes:
        keys = list(axes)
        grid = [dict(zip(keys, combo)) for combo in itertools.product(*(axes[k] for k in keys))]
    if not grid and not extra:
        grid = [{}]  # no axes: the base scene is the one point
    points = [_resolve(base, p) for p in grid + extra]
    return Sweep(base=base, axes=axes, extra_points=extra, points=points, text=text, path=path)


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep file (TOML); see the module docstring for its tables."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML: {exc}") from None
    try:
        return sweep_from_dict(data, root=path.parent, text=text, path=path)
    except SweepError as exc:
        raise SweepError(f"{path}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# One point, on a worker

def cpu_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. a SLURM allocation)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def point_status(folder: str | Path) -> str:
    """"absent", "running", "interrupted", "finished" or "failed" for a point folder:
    the run's status.json, except that an error.txt beside an unfinished run means failed."""
    from ..run.runner import read_status
    folder = Path(folder)
    status = read_status(folder)["status"] if folder.is_dir() else "absent"
    if status != "finished" and (folder / ERROR_FILE).exists():
        return "failed"
    return status


def point_error(folder: str | Path) -> str:
    """The first line of a failed point's error (error.txt, else status.json's message)."""
    from ..run.runner import read_status
    folder = Path(folder)
    if (folder / ERROR_FILE).exists():
        return (folder / ERROR_FILE).read_text().split("\n", 1)[0]
    status = read_status(folder)
    return status.get("message", "") if status["status"] == "failed" else ""


def write_error(folder: Path, exc: BaseException | str, tb: str = "") -> str:
    """Write error.txt (first line ``Type: message``, then the traceback); return the first line."""
    if isinstance(exc, BaseException):
        first = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    else:
        first = str(exc)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ERROR_FILE).write_text(first + "\n\n" + tb)
    return first


@contextmanager
def _folder_lock(folder: Path):
    """Hold an exclusive POSIX lock on folder/.lock (works over NFS with lockd): a worker
    left over from a killed sweep finishes its point before a new one takes it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(folder / LOCK_FILE, "a+") as fh:
        fcntl.lockf(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.lockf(fh, fcntl.LOCK_UN)


def _threads_here(threads: int | None, host_slots: Mapping[str, int] | None) -> int:
    """OpenMM CPU threads for one run on this worker: ``threads`` if given, else
    cores // (Dask task slots on this host), at least 1."""
    if threads:
        return int(threads)
    slots = 1
    try:
        from distributed import get_client, get_worker
        from distributed.comm import get_address_host
        worker = get_worker()
        host = get_address_host(worker.address)
        slots = (host_slots or {}).get(host)
        if not slots:  # this worker joined after the sweep started (an adaptive cluster): ask now
            try:
                slots = _host_slots(get_client()).get(host)
            except Exception:  # noqa: BLE001 - fall back to this worker alone
                slots = None
        slots = slots or worker.state.nthreads
    except (ImportError, ValueError):
        pass
    return max(1, cpu_cores() // max(1, int(slots)))


def run_point(folder: str, tables: dict, threads: int | None = None, host_slots: dict | None = None,
              retry_failed: bool = True) -> dict:
    """Run one point into ``folder`` (the function a Dask worker runs).

    ``tables`` is the resolved scene as plain tables.  A finished run is left
    alone; a run with a checkpoint is resumed (``Run(None, folder, resume=True)``,
    with the thread count it was started with, so that it continues the same
    trajectory); anything else starts afresh.  On the CPU platform, when the scene
    does not set ``run.threads``, a new run gets ``threads`` (or cores divided by
    the task slots of this host).  Never raises for a failing run: the error goes
    to error.txt and the result.

    Returns {"name", "status" ("finished" | "failed" | "skipped"), "error", "threads"}."""
    from ..run.runner import Run
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    result = {"name": folder.name, "status": "finished", "error": "", "threads": None}
    with _folder_lock(folder):
        status = point_status(folder)
        if status == "finished" or (status == "failed" and not retry_failed):
            result["status"] = "skipped"
            return result
        (folder / ERROR_FILE).unlink(missing_ok=True)
        try:
            if (folder / "scene.toml").exists() and (folder / "checkpoint.chk").exists():
                run = Run(None, folder, resume=True, progress=False)
            else:
                scene = scene_from_dict(tables)
                if scene.run.platform == "CPU" and scene.run.threads is None:
                    scene = replace(scene, **{"run.threads": _threads_here(threads, host_slots)})
                run = Run(scene, folder, overwrite=True, progress=False)
            result["threads"] = run.scene.run.threads
            run.run()
        except Exception as exc:  # noqa: BLE001 - a point's failure must not stop the sweep
            result["status"] = "failed"
            result["error"] = write_error(folder, exc, traceback.format_exc())
    return result


# ---------------------------------------------------------------------------------------------
# The sweep, on a cluster

def _write_point_files(folder: Path, point: Point) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    info = {"name": point.name, "params": point.params}
    if point.scene is None:
        info["tables"] = point.tables  # what was asked for, since no scene.toml will say it
    text = json.dumps(info, indent=1, sort_keys=True, default=repr) + "\n"
    path = folder / POINT_FILE
    if not path.exists():
        path.write_text(text)  # never rewritten: a finished point's files stay untouched
    if point.scene is None and point_status(folder) != "failed":
        write_error(folder, point.error, "The point's values make no valid scene; nothing was run.\n")


def _write_index(out: Path, sweep: Sweep) -> None:
    """DIR/points.csv: one line per point of the sweep file: folder, status, axis values."""
    import csv
    keys = sorted({k for p in sweep.points for k in p.params})
    with open(out / "points.csv.tmp", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", "status"] + keys)
        for p in sweep.points:
            w.writerow([p.name, point_status(out / p.name)] + [p.params.get(k, "") for k in keys])
    os.replace(out / "points.csv.tmp", out / "points.csv")


def _host_slots(client) -> dict[str, int]:
    from distributed.comm import get_address_host
    slots: dict[str, int] = {}
    for addr, info in client.scheduler_info()["workers"].items():
        host = get_address_host(addr)
        slots[host] = slots.get(host, 0) + int(info.get("nthreads", 1))
    return slots


def _dashboard(client) -> str | None:
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - the link is a courtesy
        return None


def run_sweep(sweep: Sweep | str | Path, out: str | Path, *, client=None, scheduler: str | None = None,
              n_workers: int | None = None, threads_per_run: int | None = None, retry_failed: bool = True,
              progress: bool = True, log=print) -> list[dict]:
    """Run every point of ``sweep`` into ``out/<point>``; return one result per point.

    Cluster: ``client`` (a distributed.Client) if given; else ``scheduler`` (an
    address such as ``tcp://host:8786``, or the path of a scheduler file); else a
    LocalCluster here of ``n_workers`` worker processes (default: as many as
    cores, at most one per pending point), one thread each, each run with
    ``threads_per_run`` OpenMM threads (default: cores // workers).  On a given
    cluster ``threads_per_run`` defaults to each host's cores divided by its
    Dask threads.

    Finished points are skipped, unfinished ones resumed, failed ones retried
    (unless ``retry_failed`` is False); a point that fails records its error in
    its folder and the others go on.  Each result: {"name", "params", "status"
    ("finished", "failed", "skipped"), "error"}."""
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if sweep.text:
        (out / "sweep.toml").write_text(sweep.text)

    results: dict[str, dict] = {}
    pending: list[Point] = []
    for p in sweep.points:
        if p.name in results or any(q.name == p.name for q in pending):
            log(f"point {p.params} is the same scene as an earlier one ({p.name}); run once")
            continue
        _write_point_files(out / p.name, p)
        status = point_status(out / p.name)
        if p.scene is None:
            results[p.name] = {"name": p.name, "params": p.params, "status": "failed", "error": p.error}
        elif status == "finished" or (status == "failed" and not retry_failed):
            results[p.name] = {"name": p.name, "params": p.params, "status": "skipped",
                               "error": point_error(out / p.name)}
        else:
            pending.append(p)
    n_points = len(results) + len(pending)
    _write_index(out, sweep)
    log(f"{n_points} points: {len(pending)} to run, "
        f"{sum(r['status'] == 'skipped' for r in results.values())} done before, "
        f"{sum(r['status'] == 'failed' for r in results.values())} invalid")

    if pending:
        with _cluster(client, scheduler, n_workers, len(pending), log) as (cl, local_workers, dashboard):
            if local_workers:
                threads = threads_per_run or max(1, cpu_cores() // local_workers)
            else:
                threads = threads_per_run
            slots = _host_slots(cl)
            link = _dashboard(cl) if dashboard else None
            if link:
                log(f"Dask dashboard: {link}")
            _run_pending(cl, out, pending, threads, slots, retry_failed, results, n_points, progress)
    _write_index(out, sweep)
    ordered = []
    seen = set()
    for p in sweep.points:
        if p.name not in seen:
            seen.add(p.name)
            ordered.append(results[p.name])
    failed = [r for r in ordered if r["status"] == "failed"]
    for r in failed:
        log(f"failed: {r['name']} {r['params']}: {r['error']}")
    return ordered


@contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None):
    """A distributed.Client to ``scheduler`` (address or scheduler file), or to a new LocalCluster
    of ``n_workers`` processes of one thread (default: one per core); closed on exit."""
    with _cluster(None, scheduler, n_workers, n_workers or cpu_cores(), lambda *a: None) as (c, _, _d):
        yield c


@contextmanager
def _cluster(client, scheduler, n_workers, n_pending, log):
    """Yield (client, n_local_workers or None, whether a dashboard may be there) and close
    what was opened here."""
    if client is not None:
        yield client, None, True
        return
    from distributed import Client, LocalCluster
    if scheduler is not None:
        if Path(scheduler).is_file():
            c = Client(scheduler_file=str(scheduler))
        else:
            c = Client(scheduler)
        try:
            yield c, None, True
        finally:
            c.close()
        return
    n = n_workers or max(1, min(cpu_cores(), n_pending))
    try:
        import bokeh  # noqa: F401 - the dashboard's pages need it
        dashboard = ":8787"  # Dask takes another port if this one is busy
    except ImportError:
        dashboard = ":0"
        log("(the Dask dashboard needs bokeh: pip install 'bokeh>=3.1')")
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=dashboard)
    c = Client(cluster)
    try:
        yield c, n, dashboard == ":8787"
    finally:
        c.close()
        cluster.close()


def _run_pending(client, out, pending, threads, slots, retry_failed, results, n_points, progress):
    from distributed import as_completed
    from tqdm.auto import tqdm
    futures = {}
    for p in pending:
        fut = client.submit(run_point, str(out / p.name), scene_to_dict(p.scene), threads, slots,
                            retry_failed, pure=False, key=f"omm-point-{p.name}-{os.urandom(4).hex()}")
        futures[fut] = p
    done = n_points - len(pending)
    bar = tqdm(total=n_points, initial=done, unit="point", disable=not progress, dynamic_ncols=True)
    n_failed = 0
    try:
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                r = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. the worker died (KilledWorker)
                r = {"name": p.name, "status": "failed", "error": write_error(out / p.name, exc,
                                                                             traceback.format_exc())}
            results[p.name] = {"name": p.name, "params": p.params, "status": r["status"], "error": r["error"]}
            n_failed += r["status"] == "failed"
            bar.set_postfix_str(f"failed={n_failed}", refresh=False)
            bar.update(1)
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        bar.close()
