"""Running a sweep's points (``spec``) on Dask, each into its own run folder.

Points run with dask.distributed (:func:`run_sweep`): by default on a
LocalCluster in this process, one run per worker and ``run.threads`` set so
that the runs together use each core once; or on any existing cluster
(``scheduler=ADDRESS`` or a scheduler file, or ``client=``), e.g. one that
dask-jobqueue started on SLURM or PBS (docs/sweeps.md).  A restarted sweep
skips finished points, resumes unfinished ones from their checkpoints
(``Run(None, dir, resume=True)``), and retries failed ones.
"""

from __future__ import annotations

import json
import logging
import os
import traceback
from contextlib import contextmanager
from pathlib import Path
from typing import Mapping

# SECTIONS: the scene's tables and their classes, so that a table added to scenes is an axis at once
from ..model.scene import replace, scene_from_dict, scene_to_dict
from ..run.ownership import check_folder, mark_folder
from .spec import ERROR_FILE, LOCK_FILE, POINT_FILE, Point, Sweep, load_sweep

__all__ = ["point_status", "point_error", "run_point", "run_sweep", "dask_client", "cpu_cores"]


# ---------------------------------------------------------------------------------------------
# One point, on a worker


def cpu_cores() -> int:
    """The cores this process may run on (its CPU affinity, e.g. a SLURM allocation).

    Returns
    -------
    int
        The number of cores (``os.cpu_count()`` where there is no affinity, at least 1).
    """
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def point_status(folder: str | Path) -> str:
    """The status of a point folder: the run's status.json, but failed where error.txt says so.

    Parameters
    ----------
    folder : str or Path
        The point folder.

    Returns
    -------
    str
        "absent", "running", "interrupted", "stopped", "finished" or "failed": the run's status.json,
        except that an error.txt beside an unfinished run, or a damaged status.json, means failed, and
        a "running" run whose folder no process holds (:func:`~omm_coreshell.run.ownership.is_locked`)
        is "stopped": killed (kill -9, a worker lost), to be resumed from its last checkpoint.
    """
    from ..run.folder import RunFolderError, read_status
    from ..run.ownership import is_locked

    folder = Path(folder)
    try:
        status = read_status(folder)["status"] if folder.is_dir() else "absent"
    except RunFolderError:
        return "failed"
    if status != "finished" and (folder / ERROR_FILE).exists():
        return "failed"
    if status == "running" and not is_locked(folder):
        return "stopped"
    return status


def point_error(folder: str | Path) -> str:
    """The first line of a failed point's error (error.txt, else status.json's message).

    Parameters
    ----------
    folder : str or Path
        The point folder.

    Returns
    -------
    str
        The first line of error.txt, or status.json's message when its status is "failed", else "".
    """
    from ..run.folder import RunFolderError, read_status

    folder = Path(folder)
    if (folder / ERROR_FILE).exists():
        return (folder / ERROR_FILE).read_text().split("\n", 1)[0]
    try:
        status = read_status(folder)
    except RunFolderError as exc:
        return str(exc)
    return status.get("message", "") if status["status"] == "failed" else ""


def write_error(folder: Path, exc: BaseException | str, tb: str = "") -> str:
    """Write error.txt (first line ``Type: message``, then the traceback); return the first line.

    Parameters
    ----------
    folder : Path
        The point folder; made if missing.
    exc : BaseException or str
        The error (its type and the first line of its message), or the first line itself.
    tb : str, default ""
        The traceback, after a blank line.

    Returns
    -------
    str
        The first line written.
    """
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


def run_point(
    folder: str,
    tables: dict,
    threads: int | None = None,
    host_slots: dict | None = None,
    retry_failed: bool = True,
    deadline: float | None = None,
) -> dict:
    """Run one point into ``folder`` (the function a Dask worker runs).

    ``tables`` is the resolved scene as plain tables.  A finished run is left
    alone; a run with a checkpoint is resumed (``Run(None, folder, resume=True)``,
    with the thread count it was started with, so that it continues the same
    trajectory); anything else starts afresh.  On the CPU platform, when the scene
    does not set ``run.threads``, a new run gets ``threads`` (or cores divided by
    the task slots of this host).  Never raises for a failing run: the error goes
    to error.txt and the result.  ``deadline`` (``time.time()``, seconds; the sweep's --max-hours):
    the run stops cleanly there, checkpointed ("interrupted"); a point not started by then is not.

    Parameters
    ----------
    folder : str
        The point's run folder; made if missing.  Held under an exclusive lock (.lock) while the point
        runs.
    tables : dict
        The resolved scene as plain tables.
    threads : int, optional
        OpenMM CPU threads of a new run (default: cores divided by the task slots of this host).
    host_slots : dict, optional
        Host -> Dask task slots, for the default thread count.
    retry_failed : bool, default True
        Run a failed point again (else it is skipped).
    deadline : float, optional
        ``time.time()`` at which to stop, in seconds.

    Returns
    -------
    dict
        {"name", "status" ("finished" | "failed" | "skipped" | "interrupted"), "error", "threads"}.
    """
    import time

    from ..run.restart import TimeLimitReached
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
        left = None if deadline is None else (deadline - time.time()) / 3600.0
        if left is not None and left <= 0:
            result["status"] = "interrupted"
            result["error"] = "the sweep's time limit was reached before this point started"
            return result
        try:
            if (folder / "scene.toml").exists() and (folder / "checkpoint.chk").exists():
                run = Run(None, folder, resume=True, progress=False)
            else:
                scene = scene_from_dict(tables)
                if scene.run.platform == "CPU" and scene.run.threads is None:
                    scene = replace(scene, **{"run.threads": _threads_here(threads, host_slots)})
                run = Run(scene, folder, overwrite=True, progress=False)
            result["threads"] = run.scene.run.threads
            run.set_time_limit(left)
            run.run()
        except TimeLimitReached as exc:  # checkpointed; the next sweep resumes it
            result["status"] = "interrupted"
            result["error"] = str(exc)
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


def run_sweep(
    sweep: Sweep | str | Path,
    out: str | Path,
    *,
    client=None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    threads_per_run: int | None = None,
    retry_failed: bool = True,
    progress: bool = True,
    log=None,
    max_hours: float | None = None,
) -> list[dict]:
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
    its folder and the others go on.  ``max_hours``: stop cleanly before this many hours from now
    (a batch job's limit): running points checkpoint and stop ("interrupted"), points not started
    wait; the same call again resumes them.  A point whose scene is the same as an earlier one's is run
    once.  ``out`` also gets sweep.toml (the file's text) and points.csv (an index of the points).

    Parameters
    ----------
    sweep : Sweep, str or Path
        The sweep, or the path of a sweep file.
    out : str or Path
        The sweep folder; made if missing.
    client : distributed.Client, optional
        The cluster to run on.
    scheduler : str, optional
        A scheduler address or scheduler file (when there is no client).
    n_workers : int, optional
        Worker processes of the LocalCluster.
    threads_per_run : int, optional
        OpenMM CPU threads of each run.
    retry_failed : bool, default True
        Retry points that failed before.
    progress : bool, default True
        A tqdm bar over points.
    log : callable, optional
        Where progress lines go (one str each); default this module's logger at INFO (the command line
        shows them on stderr; -q hides them).
    max_hours : float, optional
        The time limit, in hours from now.

    Returns
    -------
    list of dict
        One result per distinct point, in the sweep's order: {"name", "params", "status" ("finished",
        "failed", "skipped", "interrupted"), "error"}.

    Raises
    ------
    ValueError
        If ``max_hours`` is not positive.
    SweepError
        If ``sweep`` is a path to a malformed sweep file.
    """
    import time

    deadline = None
    if max_hours is not None:
        if not max_hours > 0:
            raise ValueError(f"max_hours must be a positive number of hours, got {max_hours}")
        deadline = time.time() + 3600.0 * max_hours
    log = log or logging.getLogger(__name__).info
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = mark_folder(check_folder(out, legacy=("points.csv",)))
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
            results[p.name] = {
                "name": p.name,
                "params": p.params,
                "status": "skipped",
                "error": point_error(out / p.name),
            }
        else:
            pending.append(p)
    n_points = len(results) + len(pending)
    _write_index(out, sweep)
    log(
        f"{n_points} points: {len(pending)} to run, "
        f"{sum(r['status'] == 'skipped' for r in results.values())} done before, "
        f"{sum(r['status'] == 'failed' for r in results.values())} invalid"
    )

    if pending:
        try:
            with _cluster(client, scheduler, n_workers, len(pending), log) as (cl, local_workers, dashboard):
                if local_workers:
                    threads = threads_per_run or max(1, cpu_cores() // local_workers)
                else:
                    threads = threads_per_run
                slots = _host_slots(cl)
                link = _dashboard(cl) if dashboard else None
                if link:
                    log(f"Dask dashboard: {link}")
                _run_pending(
                    cl, out, pending, threads, slots, retry_failed, results, n_points, progress, deadline
                )
        except KeyboardInterrupt:  # SIGINT, SIGTERM, SIGHUP: the workers went with the cluster
            mark_interrupted(out, pending)
            raise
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


def mark_interrupted(out: Path, points) -> list[str]:
    """After a sweep is stopped by a signal: each point whose status.json still says "running" and whose
    folder no process holds (its worker died with the cluster before the run could say so) is marked
    "interrupted", with its last checkpoint's step.

    Parameters
    ----------
    out : Path
        The sweep folder.
    points : iterable of Point
        The points that were pending.

    Returns
    -------
    list of str
        The names of the points marked.
    """
    from ..run.folder import RunFolderError, read_status, write_status
    from ..run.ownership import is_locked

    marked = []
    for p in points:
        folder = Path(out) / p.name
        try:
            status = read_status(folder)
        except (RunFolderError, OSError):
            continue
        if status["status"] == "running" and not is_locked(folder):
            message = (
                "the sweep was stopped while this point ran; its last checkpoint is kept: run the same "
                "sweep command again to resume it"
            )
            write_status(folder, "interrupted", int(status.get("step", 0)), message)
            marked.append(p.name)
    return marked


@contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None):
    """A distributed.Client (a context manager), closed on exit.

    To ``scheduler`` (address or scheduler file), or to a new LocalCluster of ``n_workers`` processes
    of one thread (default: one per core), closed on exit too.

    Parameters
    ----------
    scheduler : str, optional
        A scheduler address or scheduler file.
    n_workers : int, optional
        Worker processes of the LocalCluster.

    Yields
    ------
    distributed.Client
        The client.
    """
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
    if n_workers is not None and (
        isinstance(n_workers, bool) or int(n_workers) != n_workers or n_workers < 1
    ):
        raise ValueError(f"n_workers must be a positive number of worker processes, got {n_workers}")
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


def _run_pending(client, out, pending, threads, slots, retry_failed, results, n_points, progress, deadline):
    from distributed import as_completed
    from tqdm.auto import tqdm

    futures = {}
    for p in pending:
        fut = client.submit(
            run_point,
            str(out / p.name),
            scene_to_dict(p.scene),
            threads,
            slots,
            retry_failed,
            deadline,
            pure=False,
            key=f"omm-point-{p.name}-{os.urandom(4).hex()}",
        )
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
                r = {
                    "name": p.name,
                    "status": "failed",
                    "error": write_error(out / p.name, exc, traceback.format_exc()),
                }
            results[p.name] = {"name": p.name, "params": p.params, "status": r["status"], "error": r["error"]}
            n_failed += r["status"] == "failed"
            bar.set_postfix_str(f"failed={n_failed}", refresh=False)
            bar.update(1)
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        bar.close()
