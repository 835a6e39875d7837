"""`omm-coreshell export`: each file opened in a real reader (ase for extended XYZ, meshio for VTK,
gsd.hoomd for GSD) holds the run's own arrays: the trajectory's positions, r - R0 from the axis,
the per-bead energies of energy_map at the frame's wall position, the modes' regions of
detect_modes, the lattice's ring and column.

The run: the shared short compression (tests/shells.py THIN, the ``thin_compression`` fixture,
exported here from a copy): a thin shell (R0 = 4, L0 = 20, 600 beads) with a 1-sigma gap to its
core, compressed at v = -0.2 to L/L0 = 0.94 (11 frames); it buckles into diamonds near
L/L0 = 0.955 (tests/analysis/test_pipeline.py), so the last frames carry a mode other than smooth.
"""

import shutil
import sys
import xml.etree.ElementTree as ET

import mdtraj as md
import numpy as np
import pandas as pd
import pytest

from omm_coreshell import build_system
from omm_coreshell.analysis.energy_map import bead_energies
from omm_coreshell.analysis.export import export_run
from omm_coreshell.analysis.modes import MODES, detect_modes
from omm_coreshell.analysis.shape import lattice_triangles
from omm_coreshell.cli import main as cli
from omm_coreshell.run.wall_track import wall_position

TERMS = ("stretch", "bend", "wca", "core", "wall_fixed", "wall_moving")
#: (index, name) of each mode: the legend every format writes
LEGEND = list(enumerate(MODES))


@pytest.fixture(scope="module")
def run(thin_compression, tmp_path_factory):
    """The run folder and, per frame, the arrays computed here from the run's own files."""
    folder, scene = thin_compression
    out = shutil.copytree(folder, tmp_path_factory.mktemp("export") / "run")
    built = build_system(scene)
    traj = md.load(str(out / "trajectory.dcd"), top=str(out / "topology.pdb"))
    report = pd.read_csv(out / "report.csv").set_index("step")
    frames = []
    for k, x32 in enumerate(traj.xyz):
        step = (k + 1) * scene.run.trajectory_interval
        x = x32.astype(float)
        fm = detect_modes(x, built.lattice, scene.shell.R0, scene.core.R_in)
        mode = np.zeros(built.lattice.n_beads, int)
        bits = np.zeros(built.lattice.n_beads, int)
        for i in range(built.lattice.n_beads):  # the last mode, in MODES order, whose region holds bead i
            held = [j for j, m in enumerate(MODES) if m in fm.modes and fm.masks[m][i]]
            mode[i] = held[-1] if held else 0
            bits[i] = sum(2**j for j in held)
        frames.append(
            {
                "step": step,
                "x32": x32,
                "w": np.hypot(x[:, 0], x[:, 1]) - scene.shell.R0,
                "energies": bead_energies(x, built, wall_moving_z=wall_position(built, step)),
                "mode": mode,
                "mode_bits": bits,
                "modes": fm.label(),
                "L_over_L0": report.loc[step, "L_over_L0"],
            }
        )
    assert any(f["modes"] != "smooth" for f in frames)  # the fields are tested on a buckled shell too
    return out, scene, built, frames


def _check_fields(fields, f, built):
    """fields: name -> per-bead array as a reader gave it."""
    np.testing.assert_allclose(fields["radial_displacement"], f["w"], rtol=1e-9, atol=1e-12)
    for t in TERMS:
        np.testing.assert_allclose(fields[f"E_{t}"], f["energies"][t], rtol=1e-9, atol=1e-12)
    assert "E_clamp" not in fields  # the scene has no clamp
    np.testing.assert_array_equal(fields["mode"], f["mode"])
    np.testing.assert_array_equal(fields["mode_bits"], f["mode_bits"])
    np.testing.assert_array_equal(fields["ring"], built.lattice.ring)
    np.testing.assert_array_equal(fields["column"], built.lattice.column)


def test_extended_xyz_read_by_ase(run):
    ase_io = pytest.importorskip("ase.io", reason="ase is in the test extra: pip install -e '.[test]'")
    out, scene, built, frames = run
    (path,) = export_run(out, "xyz")
    atoms = ase_io.read(path, index=":")
    assert len(atoms) == len(frames)
    for a, f in zip(atoms, frames):
        # 9 significant digits: the trajectory's float32 exactly
        np.testing.assert_array_equal(a.positions.astype(np.float32), f["x32"])
        assert a.info["step"] == f["step"] and a.info["modes"] == f["modes"]
        assert a.info["L_over_L0"] == pytest.approx(f["L_over_L0"], rel=1e-15)
        assert a.info["time"] == pytest.approx(f["step"] * scene.dynamics.dt, rel=1e-15)
        _check_fields(a.arrays, f, built)
        np.testing.assert_array_equal(a.arrays["radius"], 0.5)


def test_the_per_bead_energies_sum_to_the_report(run):
    """An independent check of the exported energies: per term they sum to the force group's energy
    that OpenMM wrote in report.csv at the same step (from float64 positions, the file's are float32)."""
    ase_io = pytest.importorskip("ase.io", reason="ase is in the test extra: pip install -e '.[test]'")
    out, scene, built, frames = run
    (path,) = export_run(out, "xyz", out=out / "sums")
    report = pd.read_csv(out / "report.csv").set_index("step")
    for a in ase_io.read(path, index=":"):
        row = report.loc[a.info["step"]]
        for col, terms in (("E_stretch", ["stretch"]), ("E_bend", ["bend"]), ("E_core", ["core"])):
            total = sum(a.arrays[f"E_{t}"].sum() for t in terms)
            assert total == pytest.approx(row[col], rel=2e-3, abs=1e-3)


def test_vtk_read_by_meshio(run):
    meshio = pytest.importorskip(
        "meshio", reason="meshio is in the viewers extra: pip install -e '.[viewers]'"
    )
    out, scene, built, frames = run
    files = export_run(out, "vtk", every=2)
    pvd, vtus = files[0], files[1:]
    assert pvd.name == "shell.pvd" and len(vtus) == len(frames[::2])
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert [d.get("file") for d in sets] == [p.name for p in vtus]
    tri = lattice_triangles(built.lattice)
    for d, path, f in zip(sets, vtus, frames[::2]):
        assert float(d.get("timestep")) == pytest.approx(f["step"] * scene.dynamics.dt, rel=1e-15)
        mesh = meshio.read(path)
        np.testing.assert_array_equal(mesh.points, f["x32"].astype(float))
        np.testing.assert_array_equal(mesh.cells_dict["triangle"], tri)
        _check_fields(mesh.point_data, f, built)
        # the mode legend, as field data (ParaView lists it with the dataset)
        assert {k: v.tolist() for k, v in mesh.field_data.items()} == {f"mode_{m}": [k] for k, m in LEGEND}


def test_gsd_read_by_gsd_hoomd(run):
    hoomd = pytest.importorskip(
        "gsd.hoomd", reason="gsd is in the viewers extra: pip install -e '.[viewers]'"
    )
    out, scene, built, frames = run
    (path,) = export_run(out, "gsd")
    with hoomd.open(str(path)) as traj:
        assert len(traj) == len(frames)
        for g, f in zip(traj, frames):
            assert g.configuration.step == f["step"]
            np.testing.assert_array_equal(g.particles.position, f["x32"])
            assert (np.abs(g.particles.position) < np.asarray(g.configuration.box[:3]) / 2).all()
            np.testing.assert_array_equal(g.bonds.group, built.lattice.bonds)
            assert g.particles.type_shapes == [{"type": "Sphere", "diameter": 1.0}]  # radius 0.5
            fields = {k.split("/", 1)[1]: v for k, v in g.log.items() if k.startswith("particles/")}
            _check_fields(fields, f, built)
            assert float(g.log["L_over_L0"][0]) == pytest.approx(f["L_over_L0"], rel=1e-15)
            assert {k: g.log[f"mode_{m}"].tolist() for k, m in LEGEND} == {k: [k] for k, _ in LEGEND}


def test_cli_every_and_out(run, tmp_path, capsys):
    ase_io = pytest.importorskip("ase.io", reason="ase is in the test extra: pip install -e '.[test]'")
    out, scene, built, frames = run
    code = cli.main(
        cli.parse_args(["export", str(out), "--format", "xyz", "--every", "3", "--out", str(tmp_path)])
    )
    assert code == 0 and str(tmp_path / "shell.xyz") in capsys.readouterr().out
    steps = [a.info["step"] for a in ase_io.read(tmp_path / "shell.xyz", index=":")]
    assert steps == [f["step"] for f in frames[::3]]
    assert cli.main(cli.parse_args(["export", str(tmp_path), "--format", "xyz"])) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_a_missing_viewers_package_is_named(run, tmp_path, monkeypatch, capsys):
    out, scene, built, frames = run
    monkeypatch.setitem(sys.modules, "meshio", None)  # import meshio now raises ImportError
    with pytest.raises(RuntimeError, match=r"omm_coreshell\[viewers\]"):
        export_run(out, "vtk", out=tmp_path)
    assert not list(tmp_path.iterdir())  # nothing written before the check
    assert cli.main(cli.parse_args(["export", str(out), "--format", "vtk", "--out", str(tmp_path)])) == 2
    assert "viewers" in capsys.readouterr().err
