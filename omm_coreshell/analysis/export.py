"""A run folder's shell for OVITO, ParaView and HOOMD tools: extended XYZ, VTK or GSD.

``export_run(DIR, fmt)`` reads ``scene.toml``, ``report.csv``, ``topology.pdb`` and
``trajectory.dcd`` and writes, per exported frame, the bead positions (sigma, which is nm in the
run's OpenMM files) with these per-bead fields:

- ``radial_displacement``: ``r - R0`` (sigma), r measured from the axis x = y = 0 for a shell
  with a core, from the frame's centroid without one (as the mode analysis does);
- ``E_stretch``, ``E_bend``, ``E_wca``, ``E_core``, ``E_wall_fixed``, ``E_wall_moving``,
  ``E_clamp``: the energy of each term the scene has, given to beads as ``energy_map`` does
  (epsilon; each sums over the beads to that term's energy).  With ``plasticity =
  "permanent_set"`` the bend energy is measured from the built rest angles: the trajectory does
  not hold the set ones;
- ``mode``: the index in :data:`~omm_coreshell.analysis.modes.MODES` (:data:`MODE_LEGEND`:
  0 smooth, 1 groove, 2 bend, 3 spiral, 4 ladder, 5 diamond, 6 wrinkle, 7 sagging) of the last
  mode, in that order, whose region (``detect_modes``' bead masks, the regions of modes.csv) holds
  the bead; 0 where none does; ``mode_bits``: the sum of ``2**index`` over every mode whose region
  holds the bead.  Each format carries the legend: ``mode_codes="0=smooth 1=groove ..."`` on every
  XYZ comment line, the integer field data ``mode_smooth = 0``, ``mode_groove = 1``, ... in every
  .vtu (and a comment in .pvd and .vtu), the same names as ``log/mode_smooth``, ... in GSD;
- ``ring``, ``column``: the lattice indices (ring j, half-bead column u = 2 i + j % 2);
- ``radius``: 0.5 sigma, the bead radius for the viewer.

Formats (``FORMATS``):

- ``xyz``: ``shell.xyz``, extended XYZ, one block per frame; the comment line has
  ``Properties=...`` (so OVITO and ase read every column as a named property), ``step``,
  ``time`` (tau), ``L_over_L0`` and the frame's ``modes``.  Positions are written with 9
  significant digits (exact for the trajectory's float32), the fields with 10;
- ``vtk``: ``shell_<step>.vtu`` per frame, the triangulated surface (``shape.lattice_triangles``)
  as a VTK XML unstructured grid of triangles with the fields as point data (float64), and
  ``shell.pvd``, the collection ParaView opens as a time series (time in tau).  Needs meshio;
- ``gsd``: ``shell.gsd``, one frame per exported frame (HOOMD schema: positions float32,
  one type "bead", a sphere of diameter 1, the bonds), the fields as ``log/particles/<name>``
  and ``log/L_over_L0``, ``log/time``.  Needs gsd.

meshio and gsd are the ``viewers`` extra (``pip install 'omm_coreshell[viewers]'``); extended XYZ
needs nothing beyond the package.
"""

from __future__ import annotations

import io
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..model.forces import build_system
from ..run.folder import RunFolderError, not_a_run_folder
from ..run.integrity import read_report, read_run_scene
from ..run.ownership import check_folder, mark_folder
from ..run.wall_track import report_track, wall_track
from .energy_map import bead_energies
from .modes import MODES, detect_modes
from .pipeline import iter_frames
from .shape import lattice_coordinates, lattice_triangles

__all__ = [
    "FORMATS",
    "VIEWERS_EXTRA",
    "MODE_LEGEND",
    "MODE_CODES",
    "ExportFrame",
    "export_frames",
    "export_run",
    "mode_fields",
]

#: The formats of :func:`export_run`.
FORMATS = ("xyz", "vtk", "gsd")
#: How to install what the vtk and gsd formats need.
VIEWERS_EXTRA = "pip install 'omm_coreshell[viewers]'"
#: The bead radius written for the viewers (sigma).
BEAD_RADIUS = 0.5
#: The mode codes of the ``mode`` field, as the docstrings and docs/analysis.md write them.
MODE_LEGEND = ", ".join(f"{k} {m}" for k, m in enumerate(MODES))
#: The legend as the exports write it: ``mode_<name>`` -> its index in MODES.
MODE_CODES = {f"mode_{m}": k for k, m in enumerate(MODES)}
#: The energy fields, in order, and the force group each reads.
TERMS = ("stretch", "bend", "wca", "core", "wall_fixed", "wall_moving", "clamp")


class ExportFrame:
    """One exported frame.

    Parameters
    ----------
    step : int
        The frame's step.
    time : float
        Its time, in tau.
    L_over_L0 : float
        L/L0 at the frame.
    positions : ndarray, shape (n_beads, 3)
        Bead positions in sigma.
    fields : dict
        Name -> shape=(n_beads,) array, in the order they are written.
    modes : str
        The frame's modes, ';'-separated.
    """

    def __init__(self, step, time, L_over_L0, positions, fields, modes):
        self.step, self.time, self.L_over_L0 = int(step), float(time), float(L_over_L0)
        self.positions, self.fields, self.modes = positions, fields, modes


def _require(module: str, fmt: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise RuntimeError(
            f"the {fmt} format needs the {module} package, which is not installed: {VIEWERS_EXTRA} "
            "(the 'viewers' extra), or use --format xyz"
        ) from None


def mode_fields(frame_modes, n_beads: int) -> tuple[np.ndarray, np.ndarray]:
    """(mode, mode_bits) per bead from a FrameModes (see the module docstring).

    Parameters
    ----------
    frame_modes : FrameModes
        The frame's modes (:func:`~omm_coreshell.analysis.modes.detect_modes`); modes without a bead
        mask are left out.
    n_beads : int
        Number of beads.

    Returns
    -------
    mode : ndarray of int32, shape (n_beads,)
        Index in MODES of the last mode whose region holds the bead; 0 where none does.
    mode_bits : ndarray of int32, shape (n_beads,)
        Sum of ``2**index`` over every mode whose region holds the bead.
    """
    mode = np.zeros(n_beads, np.int32)
    bits = np.zeros(n_beads, np.int32)
    for k, name in enumerate(MODES):
        mask = frame_modes.masks.get(name)
        if name not in frame_modes.modes or mask is None:
            continue
        mode[mask] = k
        bits[mask] |= 1 << k
    return mode, bits


def export_frames(run_dir: str | Path, every: int = 1, built=None):
    """Yield an :class:`ExportFrame` for every ``every``-th frame of the run's trajectory.

    L/L0 is report.csv's at the frame's step, else the walls' L0 + v t (NaN without walls).

    Parameters
    ----------
    run_dir : str or Path
        The run folder.
    every : int, default 1
        Export every n-th frame.
    built : BuiltSystem, optional
        The run's BuiltSystem, if the caller has it (default: built from scene.toml).

    Yields
    ------
    ExportFrame
        One per exported frame, in order.

    Raises
    ------
    RunFolderError
        If ``run_dir`` is not a run folder.
    """
    run_dir = Path(run_dir)
    problem = not_a_run_folder(run_dir)
    if problem:
        raise RunFolderError(problem)
    scene = read_run_scene(run_dir)
    built = built if built is not None else build_system(scene)
    lat = built.lattice
    R_in = scene.core.R_in if scene.core is not None else None
    center = (0.0, 0.0) if R_in is not None else "centroid"
    report = read_report(run_dir)
    l_over_l0, time_of = report_track(scene, report), report_track(scene, report, "time")
    wall_z = wall_track(built, report) if scene.walls is not None else None
    for _, step, pos in iter_frames(run_dir, every):
        x = l_over_l0(step)
        fm = detect_modes(pos, lat, lat.R0, R_in)
        zm = wall_z(step) if wall_z is not None else None
        energies = bead_energies(pos, built, wall_moving_z=zm)
        mode, bits = mode_fields(fm, lat.n_beads)
        fields = {"radial_displacement": lattice_coordinates(pos, lat, center=center).w.reshape(-1)}
        fields.update({f"E_{t}": energies[t] for t in TERMS if t in energies})
        fields.update(
            mode=mode,
            mode_bits=bits,
            ring=lat.ring.astype(np.int32),
            column=lat.column.astype(np.int32),
            radius=np.full(lat.n_beads, BEAD_RADIUS),
        )
        yield ExportFrame(step, time_of(step), x, pos, fields, fm.label())


def export_run(run_dir: str | Path, fmt: str, every: int = 1, out: str | Path | None = None) -> list[Path]:
    """Export a run folder's trajectory (every ``every``-th frame) as ``fmt`` into ``out``.

    Parameters
    ----------
    run_dir : str or Path
        The run folder.
    fmt : str
        "xyz", "vtk" or "gsd" (:data:`FORMATS`).
    every : int, default 1
        Export every n-th frame.
    out : str or Path, optional
        The folder written into; made if missing; default ``run_dir/export``.

    Returns
    -------
    list of Path
        The files written (vtk: shell.pvd first, then the .vtu files).

    Raises
    ------
    ValueError
        For an unknown format, or ``every`` below 1.
    RunFolderError
        If ``run_dir`` is not a run folder.
    RuntimeError
        Naming the viewers extra, if the format's package is not installed.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    run_dir = Path(run_dir)
    writer = {"xyz": _XYZWriter, "vtk": _VTKWriter, "gsd": _GSDWriter}[fmt]
    writer.check()
    problem = not_a_run_folder(run_dir)
    if problem:
        raise RunFolderError(problem)
    built = build_system(read_run_scene(run_dir))
    out = Path(out) if out is not None else run_dir / "export"
    # a folder of other files is not written into; one of an older export (shell.*) is the package's
    older = out.is_dir() and all(p.name.startswith("shell") for p in out.iterdir())
    mark_folder(check_folder(out, overwrite=older, legacy=()))
    w = writer(out, built.lattice)
    try:
        for frame in export_frames(run_dir, every, built):
            w.write(frame)
    finally:
        files = w.close()
    return files


# Writers -------------------------------------------------------------------------------------------


class _XYZWriter:
    name = "shell.xyz"

    @staticmethod
    def check():
        pass

    def __init__(self, out: Path, lattice):
        self.path = out / self.name
        self.fh = open(self.path, "w")

    def write(self, f: ExportFrame) -> None:
        props = ["species:S:1", "pos:R:3"]
        cols = [f.positions[:, 0], f.positions[:, 1], f.positions[:, 2]]
        fmts = ["%s", "%.9g", "%.9g", "%.9g"]
        for name, values in f.fields.items():
            integer = np.issubdtype(values.dtype, np.integer)
            props.append(f"{name}:{'I' if integer else 'R'}:1")
            cols.append(values)
            fmts.append("%d" if integer else "%.10g")
        mode_codes = " ".join(f"{k}={m}" for k, m in enumerate(MODES))
        self.fh.write(
            f"{len(f.positions)}\n"
            f"Properties={':'.join(props)} step={f.step} time={f.time!r} L_over_L0={f.L_over_L0!r} "
            f'modes="{f.modes}" mode_codes="{mode_codes}" pbc="F F F"\n'
        )
        line = " ".join(fmts) + "\n"
        buf = io.StringIO()
        for row in zip(*(c.tolist() for c in cols)):
            buf.write(line % ("C", *row))
        self.fh.write(buf.getvalue())

    def close(self) -> list[Path]:
        self.fh.close()
        return [self.path]


class _VTKWriter:
    @staticmethod
    def check():
        _require("meshio", "vtk")

    def __init__(self, out: Path, lattice):
        self.meshio = _require("meshio", "vtk")
        self.out = out
        for old in out.glob("shell_*.vtu"):  # a previous export's frames would join the series
            old.unlink()
        self.triangles = lattice_triangles(lattice)
        self.files: list[tuple[float, Path]] = []

    def write(self, f: ExportFrame) -> None:
        path = self.out / f"shell_{f.step:09d}.vtu"
        mesh = self.meshio.Mesh(
            np.asarray(f.positions, float),
            [("triangle", self.triangles)],
            point_data={k: np.asarray(v) for k, v in f.fields.items()},
        )
        mesh.write(path, file_format="vtu")
        _add_vtu_legend(path)
        self.files.append((f.time, path))

    def close(self) -> list[Path]:
        pvd = self.out / "shell.pvd"
        rows = "".join(
            f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(p.name)}/>\n' for t, p in self.files
        )
        pvd.write_text(
            f'<?xml version="1.0"?>\n<!-- {_LEGEND_COMMENT} -->\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n"
        )
        return [pvd] + [p for _, p in self.files]


_LEGEND_COMMENT = f"mode: {MODE_LEGEND}; mode_bits: the sum of 2^mode over the bead's modes"


def _add_vtu_legend(path: Path) -> None:
    """The mode legend into a .vtu meshio wrote: integer field data (``mode_smooth`` = 0, ...), which
    ParaView lists with the dataset, and a comment (meshio writes no field data to VTU itself)."""
    arrays = "".join(
        f'<DataArray type="Int32" Name="{name}" NumberOfTuples="1" format="ascii">{k}</DataArray>\n'
        for name, k in MODE_CODES.items()
    )
    text = path.read_text()
    grid = "<UnstructuredGrid>"
    if text.count(grid) != 1:
        raise RuntimeError(f"{path}: not the VTU file meshio writes (one {grid} element)")
    legend = f"<!-- {_LEGEND_COMMENT} -->\n{grid}\n<FieldData>\n{arrays}</FieldData>"
    path.write_text(text.replace(grid, legend))


class _GSDWriter:
    name = "shell.gsd"

    @staticmethod
    def check():
        _require("gsd.hoomd", "gsd")

    def __init__(self, out: Path, lattice):
        self.hoomd = _require("gsd.hoomd", "gsd")
        self.path = out / self.name
        self.fh = self.hoomd.open(str(self.path), mode="w")
        self.lattice = lattice
        self.bonds = lattice.bonds.astype(np.uint32)
        # a box that holds the built shell with room to bulge; a frame that leaves it widens it
        half = np.array([2 * lattice.R0 + 5, 2 * lattice.R0 + 5, lattice.length + 5])
        self.half = half

    def write(self, f: ExportFrame) -> None:
        frame = self.hoomd.Frame()
        n = len(f.positions)
        pos = np.asarray(f.positions, np.float32)
        half = np.maximum(self.half, np.abs(pos).max(axis=0) + 1)
        frame.configuration.step = f.step
        frame.configuration.box = [*(2 * half).tolist(), 0.0, 0.0, 0.0]
        frame.configuration.dimensions = 3
        frame.particles.N = n
        frame.particles.position = pos
        frame.particles.types = ["bead"]
        frame.particles.typeid = np.zeros(n, np.uint32)
        frame.particles.diameter = np.full(n, 2 * BEAD_RADIUS, np.float32)
        # OVITO takes the type's radius from its shape (the diameter above is GSD's default, not stored)
        frame.particles.type_shapes = [{"type": "Sphere", "diameter": 2 * BEAD_RADIUS}]
        frame.bonds.N = len(self.bonds)
        frame.bonds.types = ["shell"]
        frame.bonds.typeid = np.zeros(len(self.bonds), np.uint32)
        frame.bonds.group = self.bonds
        frame.log = {f"particles/{k}": np.asarray(v) for k, v in f.fields.items() if k != "radius"}
        frame.log["L_over_L0"] = np.array([f.L_over_L0])
        frame.log["time"] = np.array([f.time])
        frame.log.update({name: np.array([k], np.int32) for name, k in MODE_CODES.items()})
        self.fh.append(frame)

    def close(self) -> list[Path]:
        self.fh.close()
        return [self.path]
