"""The shell model of omm_coreshell written for LAMMPS, and a driver for the ``lammps`` Python package.

The same energies as ``omm_coreshell.model.forces`` (reduced LJ units, ``units lj``):

- stretching: ``bond_style harmonic``, one bond type per distinct rest length,
  ``E = K (r - r0)^2`` with ``K = ks/2``.
- bending: ``angle_style harmonic`` (``K = kb/2``, theta0 in degrees) without
  plasticity; with the study's softening ``angle_style table spline N``, one
  table per distinct rest angle holding
  ``E = kb (d^2/2 - max(0, |d| - d_y)^2 / 4)``, ``d = theta - theta0``, and its
  force ``-dE/dtheta`` per degree (LAMMPS's table convention).
- excluded volume: ``pair_style lj/cut 2^(1/6) sigma`` with ``pair_modify
  shift yes``: ``E = 4 eps ((s/r)^12 - (s/r)^6) + eps`` for ``r < 2^(1/6) s``,
  bonded (1-2) pairs excluded, 1-3 and 1-4 pairs kept: ``special_bonds lj 0 1 1``.
- core: ``fix wall/region`` on a ``region cylinder ... side out`` of radius
  R_in, style ``lj126`` with cutoff 2^(1/6) sigma: LAMMPS shifts a wall's
  energy to zero at its cutoff, which is the WCA form on ``d = r - R_in``.
- end walls: ``fix wall/lj126`` at ``zlo`` (fixed) and ``zhi`` (moving, an
  equal-style variable ``z0 + v*time``), cutoff 2^(1/6) sigma: the same WCA
  form on ``z - z_fixed`` and ``z_moving - z``.
- Langevin: ``fix nve`` + ``fix langevin T T 1/gamma seed``.

:func:`minimize_lammps` relaxes the same model at a sequence of moving-wall positions with
LAMMPS's ``minimize``: the quasi-static protocol's loading path in LAMMPS
(``scripts/bench_quasistatic_lammps.py``, ``tests/validation/test_lammps_agreement.py``).

``import lammps`` needs ``libmpi.so.12``; Debian's libmpich12 ships it as
``libmpich.so.12``.  :func:`lammps_env` makes a symlink in a cache folder and
returns an environment whose ``LD_LIBRARY_PATH`` holds it; since the loader
reads that variable only at start-up, LAMMPS always runs in a child process
(:func:`run_lammps`, which runs this module with ``--worker``).  LAMMPS is an
optional extra, never a dependency of the package.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..run.quasistatic import carried

WCA_RANGE = 2.0 ** (1.0 / 6.0)
MPICH = Path("/usr/lib/x86_64-linux-gnu/libmpich.so.12")
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "omm_coreshell" / "mpi"

#: The module a LAMMPS worker process runs (``python -m WORKER_MODULE --worker JOB``).
WORKER_MODULE = "omm_coreshell.validation.lammps_model"

#: Energy terms reported by the worker, named as omm_coreshell.model.forces.GROUPS.
TERMS = ("stretch", "bend", "wca", "core", "wall_fixed", "wall_moving")


def lammps_env(base: dict | None = None) -> dict:
    """An environment in which ``import lammps`` finds libmpi.so.12.

    libmpi.so.12 is a symlink to libmpich.so.12 in ``~/.cache/omm_coreshell/mpi`` (under
    ``$XDG_CACHE_HOME`` when set).  The symlink is made only if the library is there.

    Parameters
    ----------
    base : dict, optional
        The environment to start from; default ``os.environ``.  Not modified.

    Returns
    -------
    dict
        A copy of ``base`` with the cache folder prepended to ``LD_LIBRARY_PATH`` when libmpich.so.12
        exists, else an unchanged copy.
    """
    env = dict(os.environ if base is None else base)
    if MPICH.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        link = CACHE / "libmpi.so.12"
        if not link.exists():
            try:
                link.symlink_to(MPICH)
            except FileExistsError:
                pass
        env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(CACHE), env.get("LD_LIBRARY_PATH", "")) if p)
    return env


@lru_cache(maxsize=1)
def lammps_available() -> str | None:
    """Whether LAMMPS can be started in a child process here (checked once, then cached).

    Returns
    -------
    str or None
        None if LAMMPS can be started in a child process here, else the reason it cannot.
    """
    code = (
        "import lammps; l = lammps.lammps(cmdargs=['-log', 'none', '-screen', 'none']); "
        "print(l.version()); l.close()"
    )
    try:
        p = subprocess.run(
            [sys.executable, "-c", code], env=lammps_env(), capture_output=True, text=True, timeout=120
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot start python for lammps: {exc}"
    if p.returncode != 0:
        return "cannot import lammps: " + (p.stderr.strip().splitlines() or ["?"])[-1]
    return None


# --------------------------------------------------------------------------- writing the model


def _types(values: np.ndarray, decimals: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(distinct values, 1-based type of each value), distinct up to ``decimals``."""
    uniq, inverse = np.unique(np.round(values, decimals), return_inverse=True)
    return uniq, inverse + 1


def bend_table(theta0: float, kb: float, yield_rad: float, n: int, plasticity: str = "softening") -> str:
    """One angle_style table section body: ``n`` rows ``i theta_deg E F``, F = -dE/dtheta per degree.

    The study's softening, ``E = kb (d^2/2 - max(0, |d| - d_y)^2 / 4)`` with ``d = theta - theta0``,
    or (``plasticity = "torque_halved"``) ``E = kb d^2/2`` for ``|d| <= d_y`` and
    ``kb (d^2 + d_y^2)/4`` beyond (the torque steps from ``kb d_y`` to ``kb d_y / 2``; LAMMPS'
    spline smooths the step over about one table spacing), tabulated on theta evenly from 0 to 180
    degrees.

    Parameters
    ----------
    theta0 : float
        Rest angle, in radians.
    kb : float
        Bending stiffness, in epsilon/rad^2.
    yield_rad : float
        Yield angle d_y, in radians.
    n : int
        Number of table rows.
    plasticity : str
        "softening" or "torque_halved".

    Returns
    -------
    str
        ``"N n EQ theta0_deg"``, a blank line, then the rows (E in epsilon, F in epsilon/degree).
    """
    theta = np.linspace(0.0, 180.0, n)
    d = np.deg2rad(theta) - theta0
    if plasticity == "torque_halved":
        out = np.abs(d) > yield_rad
        e = kb * np.where(out, 0.25 * (d**2 + yield_rad**2), 0.5 * d**2)
        de = kb * np.where(out, 0.5 * d, d)  # dE/dtheta per radian
    elif plasticity == "softening":
        beyond = np.maximum(0.0, np.abs(d) - yield_rad)
        e = kb * (0.5 * d**2 - 0.25 * beyond**2)
        de = kb * (d - 0.5 * beyond * np.sign(d))  # dE/dtheta per radian
    else:
        raise ValueError(f"no bend table for plasticity {plasticity!r}")
    f = -de * np.pi / 180.0
    rows = "\n".join(
        f"{i + 1} {t:.10f} {ei:.15e} {fi:.15e}" for i, (t, ei, fi) in enumerate(zip(theta, e, f))
    )
    return f"N {n} EQ {np.rad2deg(theta0):.12f}\n\n{rows}\n"


def write_model(
    built,
    folder: str | Path,
    positions: np.ndarray | None = None,
    wall_z: tuple[float, float] | None = None,
    table_points: int = 18001,
) -> dict:
    """Write the LAMMPS data file, angle tables and the model's input lines into ``folder``.

    Writes ``shell.data``, ``model.in`` and, with the softening plasticity, ``bend.table``.  The box is
    the shell's extent padded by 3 R0 + 5 sigma on each side (and 1 sigma beyond the walls).

    Parameters
    ----------
    built : BuiltSystem
        The omm_coreshell system (its scene, lattice, rest lengths and rest angles).
    folder : str or Path
        Where the files go; made if missing.
    positions : ndarray, shape (n_beads, 3), optional
        Bead positions in sigma; default the built ones.
    wall_z : tuple of float, optional
        (z_fixed, z_moving) at time 0, in sigma; default ``built.wall_z0`` (no walls when both are None).
    table_points : int, default 18001
        Rows of each bending table (softening only).

    Returns
    -------
    dict
        A job for :func:`run_lammps` (paths and the scene's dynamics): ``model`` (path of model.in),
        ``fixes`` (list of (energy term, LAMMPS fix id)), ``dynamics`` (the fix lines), ``velocity`` (the
        velocity line, "" at zero temperature) and ``n_beads``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scene, lat = built.scene, built.lattice
    sh, dyn = scene.shell, scene.dynamics
    x = np.asarray(built.positions if positions is None else positions, dtype=float)
    n = len(x)
    r_types, bond_type = _types(built.rest_lengths)
    t_types, angle_type = _types(built.rest_angles)
    # Room for the shell to bulge and move: 3 R0 + 5 beyond its extent along each axis (a box padded by
    # the longest extent in every direction makes too many neighbour bins for LAMMPS on a long shell).
    pad = 3 * sh.R0 + 5.0
    lo, hi = x.min(axis=0) - pad, x.max(axis=0) + pad
    if wall_z is None and built.wall_z0 is not None:
        wall_z = built.wall_z0
    if wall_z is not None:
        wall_z = (float(wall_z[0]), float(wall_z[1]))
    if wall_z is not None:
        lo[2] = min(lo[2], wall_z[0] - 1.0)
        hi[2] = max(hi[2], wall_z[1] + 1.0)
    bonds, angles = lat.bonds + 1, lat.angles + 1
    with open(folder / "shell.data", "w") as fh:
        fh.write("omm_coreshell shell (reduced LJ units)\n\n")
        fh.write(
            f"{n} atoms\n{len(bonds)} bonds\n{len(angles)} angles\n1 atom types\n"
            f"{len(r_types)} bond types\n{len(t_types)} angle types\n\n"
        )
        for k, (a, b) in enumerate(zip(lo, hi)):
            fh.write(f"{a:.10f} {b:.10f} {'xyz'[k]}lo {'xyz'[k]}hi\n")
        fh.write(f"\nMasses\n\n1 {dyn.mass!r}\n\nAtoms # angle\n\n")
        ids = np.arange(1, n + 1)
        np.savetxt(
            fh,
            np.column_stack([ids, np.ones(n), np.ones(n), x]),
            fmt=["%d", "%d", "%d", "%.15g", "%.15g", "%.15g"],
        )
        fh.write("\nBonds\n\n")
        np.savetxt(fh, np.column_stack([np.arange(1, len(bonds) + 1), bond_type, bonds]), fmt="%d")
        fh.write("\nAngles\n\n")
        np.savetxt(fh, np.column_stack([np.arange(1, len(angles) + 1), angle_type, angles]), fmt="%d")
    lines = [
        "units lj",
        "dimension 3",
        "boundary f f f",
        "atom_style angle",
        "atom_modify map array sort 0 0",
        f"read_data {folder / 'shell.data'}",
        "bond_style harmonic",
    ]
    lines += [f"bond_coeff {k + 1} {0.5 * sh.ks!r} {float(r)!r}" for k, r in enumerate(r_types)]
    kb = sh.bending_stiffness
    if sh.plasticity in ("softening", "torque_halved"):
        y = math.radians(sh.yield_angle)
        with open(folder / "bend.table", "w") as fh:
            for k, t0 in enumerate(t_types):
                fh.write(f"BEND{k + 1}\n{bend_table(t0, kb, y, table_points, sh.plasticity)}\n")
        lines.append(f"angle_style table spline {table_points}")
        lines += [f"angle_coeff {k + 1} {folder / 'bend.table'} BEND{k + 1}" for k in range(len(t_types))]
    else:
        lines.append("angle_style harmonic")
        lines += [
            f"angle_coeff {k + 1} {0.5 * kb!r} {math.degrees(float(t))!r}" for k, t in enumerate(t_types)
        ]
    if sh.excluded_volume:
        lines += [
            f"pair_style lj/cut {WCA_RANGE * sh.wca_sigma!r}",
            "pair_modify shift yes",
            f"pair_coeff 1 1 {sh.wca_epsilon!r} {sh.wca_sigma!r}",
        ]
    else:
        lines += ["pair_style zero 1.0", "pair_coeff * *"]
    lines += ["special_bonds lj 0.0 1.0 1.0", "neighbor 0.3 bin", "neigh_modify every 1 delay 0 check yes"]
    fixes = []
    if scene.core is not None:
        c = scene.core
        lines += [
            f"region core cylinder z 0 0 {c.R_in!r} INF INF side out units box",
            f"fix core all wall/region core lj126 {c.epsilon!r} {c.sigma!r} {c.range!r}",
            "fix_modify core energy yes",
        ]
        fixes.append(("core", "core"))
    if wall_z is not None:
        w = scene.walls
        lines += [
            f"variable zmov equal {wall_z[1]!r}+({w.v!r})*time",
            f"fix wlo all wall/lj126 zlo {wall_z[0]!r} {w.epsilon!r} {w.sigma!r} {w.range!r} units box",
            f"fix whi all wall/lj126 zhi v_zmov {w.epsilon!r} {w.sigma!r} {w.range!r} units box",
            "fix_modify wlo energy yes",
            "fix_modify whi energy yes",
        ]
        fixes += [("wall_fixed", "wlo"), ("wall_moving", "whi")]
    lines += [
        "compute e_bond all pe bond",
        "compute e_angle all pe angle",
        "compute e_pair all pe pair",
        f"timestep {dyn.dt!r}",
        "thermo_modify norm no",
        "thermo 0",
    ]
    seed = dyn.seed if dyn.seed > 0 else 12345
    dynamics = ["fix nve all nve"]
    if dyn.friction > 0:
        dynamics.append(
            f"fix lang all langevin {dyn.temperature!r} {dyn.temperature!r} {1.0 / dyn.friction!r} {seed}"
        )
    vel = (
        f"velocity all create {dyn.temperature!r} {seed} dist gaussian mom yes" if dyn.temperature > 0 else ""
    )
    (folder / "model.in").write_text("\n".join(lines) + "\n")
    return {
        "model": str(folder / "model.in"),
        "fixes": fixes,
        "dynamics": dynamics,
        "velocity": vel,
        "n_beads": n,
    }


def run_lammps(
    job: dict,
    steps: int = 0,
    threads: int = 1,
    energies: bool = True,
    forces: bool = False,
    repeats: int = 1,
    timeout: float = 1800,
) -> dict:
    """Run a job from :func:`write_model` in a child process with :func:`lammps_env`.

    Energies and forces are those of the initial configuration (``run 0``); then, if ``steps`` > 0,
    50 warm-up steps and ``repeats`` timed runs of ``steps`` steps.

    Parameters
    ----------
    job : dict
        The job returned by :func:`write_model`.
    steps : int, default 0
        Steps per timed run; 0 times nothing.
    threads : int, default 1
        OpenMP threads (LAMMPS's OMP package when > 1).
    energies : bool, default True
        Report the energy terms and the wall forces.
    forces : bool, default False
        Report the force on each bead.
    repeats : int, default 1
        Timed runs.
    timeout : float, default 1800
        Seconds the child process may take.

    Returns
    -------
    dict
        {"energies": {term: epsilon}, "wall_force": {term: force on the wall, epsilon/sigma},
        "forces": list (n_beads, 3) in epsilon/sigma if asked, "steps_per_s": [wall-clock, per repeat],
        "cpu_s_per_step": [process CPU time, per repeat], "threads": threads, "n_beads": n_beads}.

    Raises
    ------
    RuntimeError
        If LAMMPS is not available here (the reason), or with LAMMPS's last lines if it fails.
    subprocess.TimeoutExpired
        If the child process runs past ``timeout``.
    """
    reason = lammps_available()
    if reason:
        raise RuntimeError(reason)
    with tempfile.TemporaryDirectory() as tmp:
        spec = dict(job, steps=steps, threads=threads, energies=energies, forces=forces, repeats=repeats)
        return _run_worker(spec, Path(tmp), threads, timeout)


def _run_worker(spec: dict, tmp: Path, threads: int, timeout: float) -> dict:
    """Write ``spec`` to ``tmp``/job.json, run this module's worker on it in a child process with
    :func:`lammps_env` and ``threads`` OpenMP threads, and return its result.json."""
    path = tmp / "job.json"
    path.write_text(json.dumps(spec))
    env = lammps_env()
    env["OMP_NUM_THREADS"] = str(threads)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # spinning OpenMP threads lose badly on a shared machine
    p = subprocess.run(
        [sys.executable, "-m", WORKER_MODULE, "--worker", str(path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if p.returncode != 0:
        raise RuntimeError("LAMMPS worker failed:\n" + "\n".join((p.stdout + p.stderr).splitlines()[-20:]))
    return json.loads((tmp / "result.json").read_text())


def minimize_lammps(
    job: dict,
    walls: list[float],
    tolerance: float,
    style: str = "cg",
    carry_range: float | None = None,
    kicks: np.ndarray | None = None,
    max_evaluations: int = 100_000,
    timestep: float | None = None,
    modify: str = "",
    threads: int = 1,
    timeout: float = 3600,
) -> dict:
    """Relax a job from :func:`write_model` at each moving-wall position in turn, by LAMMPS's
    ``minimize``: the quasi-static protocol's loading path with LAMMPS's minimisers.

    Before each relaxation the moving wall is put at the next position (``fix wall/lj126 zhi`` at a
    constant z), the beads within ``carry_range`` ahead of it are moved with it (as
    run/quasistatic.py's ``carry_range`` does) and ``kicks[k]`` is added to the positions (the
    protocol's seeded imperfection); then ``minimize 0 tolerance max_evaluations max_evaluations``
    with ``min_modify norm max``: the largest per-bead force at most ``tolerance``, the criterion of
    :func:`omm_coreshell.run.relax.relax` (which asks, besides, for the walls' balance).

    Parameters
    ----------
    job : dict
        The job of :func:`write_model` (its ``wall_z`` the start's).
    walls : list of float
        The moving wall's positions, one relaxation each, in sigma.
    tolerance : float
        The largest force on a bead, epsilon/sigma.
    style : str, default "cg"
        LAMMPS's ``min_style`` (cg, sd, fire, quickmin; hftn refuses ``norm max``).
    carry_range : float, optional
        The wall's range, sigma; None: the beads start where they were.
    kicks : ndarray, shape (len(walls), n_beads, 3), optional
        Displacements added before each relaxation, sigma.
    max_evaluations : int, default 100000
        ``maxiter`` and ``maxeval`` of each ``minimize``.
    timestep : float, optional
        The ``timestep`` of the damped-dynamics minimisers (fire, quickmin; their largest step is
        ``tmax`` = 10 of it); default the job's (the scene's dt).
    modify : str, default ""
        More ``min_modify`` keywords (``"line forcezero"``, ``"dmax 0.2"``, ``"tmax 20"``...).
    threads : int, default 1
        OpenMP threads (LAMMPS's OMP package when > 1).
    timeout : float, default 3600
        Seconds the child process may take.

    Returns
    -------
    dict
        ``steps``: one dict per wall position with ``z``, ``evaluations`` and ``iterations`` (LAMMPS's
        count), ``stop`` (its stopping criterion), ``seconds`` (wall clock of the ``minimize``),
        ``energy`` (epsilon), ``wall_force`` (the force on the moving wall, epsilon/sigma),
        ``max_force`` and ``net_force`` (the largest bead force and |sum F_z|); ``positions``: the
        last relaxed state, (n_beads, 3) as a list; ``style`` and ``threads``.
    """
    reason = lammps_available()
    if reason:
        raise RuntimeError(reason)
    with tempfile.TemporaryDirectory() as tmp:
        kick_path = ""
        if kicks is not None:
            kicks = np.asarray(kicks, dtype=float)
            if kicks.shape != (len(walls), job["n_beads"], 3):
                raise ValueError(
                    f"kicks must have shape {(len(walls), job['n_beads'], 3)}, got {kicks.shape}"
                )
            kick_path = str(Path(tmp) / "kicks.npy")
            np.save(kick_path, kicks)
        spec = dict(
            job,
            threads=threads,
            minimize=dict(
                walls=[float(z) for z in walls],
                tolerance=float(tolerance),
                style=style,
                carry_range=None if carry_range is None else float(carry_range),
                kicks=kick_path,
                max_evaluations=int(max_evaluations),
                timestep=None if timestep is None else float(timestep),
                modify=str(modify),
                log=str(Path(tmp) / "log.lammps"),
            ),
        )
        return _run_worker(spec, Path(tmp), threads, timeout)


def _minimize_sequence(lmp, spec: dict) -> dict:
    m = spec["minimize"]
    n = int(spec["n_beads"])
    moving = dict(spec["fixes"]).get("wall_moving")
    if moving is None:
        raise ValueError("the job has no moving wall to place")
    line = next(ln for ln in Path(spec["model"]).read_text().splitlines() if ln.startswith(f"fix {moving} "))
    words = line.split()  # fix whi all wall/lj126 zhi v_zmov eps sigma range units box
    kicks = np.load(m["kicks"]) if m["kicks"] else None
    if m.get("timestep"):
        lmp.command(f"timestep {m['timestep']!r}")  # the damped-dynamics minimisers' (fire, quickmin) step
    lmp.command(f"min_style {m['style']}")
    lmp.command("min_modify norm max")
    if m.get("modify"):
        lmp.command(f"min_modify {m['modify']}")
    lmp.command("thermo_style custom step pe fnorm fmax")
    lmp.command("thermo_modify norm no")  # thermo_style resets it: pe summed, not per atom
    lmp.command("run 0")
    z_now = lmp.extract_variable("zmov", None, 0)
    steps = []
    for k, z in enumerate(m["walls"]):
        x = np.array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)
        if m["carry_range"] is not None and z < z_now:
            x = carried(x, z_now, z_now - z, m["carry_range"])
        if kicks is not None:
            x = x + kicks[k]
        lmp.scatter_atoms("x", 1, 3, (n * 3 * ctypes.c_double)(*x.ravel()))
        lmp.command(f"unfix {moving}")
        lmp.command(" ".join(words[:5] + [repr(float(z))] + words[6:]))
        lmp.command(f"fix_modify {moving} energy yes")
        t = time.perf_counter()
        lmp.command(f"minimize 0.0 {m['tolerance']!r} {m['max_evaluations']} {m['max_evaluations']}")
        seconds = time.perf_counter() - t
        f = np.array(lmp.gather_atoms("f", 1, 3)).reshape(n, 3)
        steps.append(
            {
                "z": float(z),
                "seconds": seconds,
                "energy": lmp.get_thermo("pe"),
                "wall_force": lmp.extract_fix(moving, 0, 1, 0),
                "max_force": float(np.sqrt((f**2).sum(axis=1)).max()),
                "net_force": float(abs(f[:, 2].sum())),
            }
        )
        z_now = z
    x = np.array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)
    return {"steps": steps, "positions": x.tolist()}


def _minimize_stats(log: str) -> list[tuple[int, int, str]]:
    """(iterations, force evaluations, stopping criterion) of each ``minimize`` in a LAMMPS log."""
    counts = re.findall(r"Iterations, force evaluations = (\d+) (\d+)", log)
    stops = re.findall(r"Stopping criterion = (.+)", log)
    return [(int(i), int(e), s.strip()) for (i, e), s in zip(counts, stops)]


def _worker(path: str) -> None:
    import lammps

    spec = json.loads(Path(path).read_text())
    threads = int(spec["threads"])
    minimize = spec.get("minimize")
    args = ["-log", minimize["log"] if minimize else "none", "-screen", "none", "-nocite"]
    if threads > 1:
        args += ["-sf", "omp", "-pk", "omp", str(threads)]
    lmp = lammps.lammps(cmdargs=args)
    lmp.file(spec["model"])
    if minimize:
        out = _minimize_sequence(lmp, spec)
        lmp.close()
        stats = _minimize_stats(Path(minimize["log"]).read_text())
        if len(stats) != len(out["steps"]):
            raise RuntimeError(f"the log holds {len(stats)} minimizations, not {len(out['steps'])}")
        for step, (iterations, evaluations, stop) in zip(out["steps"], stats):
            step.update(iterations=iterations, evaluations=evaluations, stop=stop)
        out.update(style=minimize["style"], threads=threads)
        Path(path).with_name("result.json").write_text(json.dumps(out))
        return
    for line in spec["dynamics"]:
        lmp.command(line)
    out = {"threads": threads, "n_beads": spec["n_beads"], "steps_per_s": [], "cpu_s_per_step": []}
    lmp.command("run 0")
    if spec["energies"]:
        e = {
            "stretch": lmp.extract_compute("e_bond", 0, 0),
            "bend": lmp.extract_compute("e_angle", 0, 0),
            "wca": lmp.extract_compute("e_pair", 0, 0),
        }
        for term, fix in spec["fixes"]:
            e[term] = lmp.extract_fix(fix, 0, 0)
        out["energies"] = e
        out["wall_force"] = {
            term: lmp.extract_fix(fix, 0, 1, 0) for term, fix in spec["fixes"] if term.startswith("wall")
        }
    if spec["forces"]:
        out["forces"] = np.array(lmp.gather_atoms("f", 1, 3)).reshape(-1, 3).tolist()
    if spec["steps"] > 0:
        if spec["velocity"]:
            lmp.command(spec["velocity"])
        lmp.command("run 50")  # warm up: neighbour lists, threads
        for _ in range(int(spec["repeats"])):
            t, c = time.perf_counter(), time.process_time()
            lmp.command(f"run {int(spec['steps'])} pre no post no")
            out["steps_per_s"].append(spec["steps"] / (time.perf_counter() - t))
            out["cpu_s_per_step"].append((time.process_time() - c) / spec["steps"])
    lmp.close()
    Path(path).with_name("result.json").write_text(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--worker":
        _worker(sys.argv[2])
    else:
        sys.exit(
            f"usage: python -m {WORKER_MODULE} --worker JOB.json (run_lammps() calls this in a child process)"
        )
