"""Issue 20, "a system.xml plain OpenMM reads": a run folder's system.xml, written with the compiled
force, is read by ``openmm.XmlSerializer`` in a Python that never imports omm_coreshell (the plugin is
in OpenMM's plugins directory, loaded by ``import openmm``) and gives the run's energy at state.xml's
positions: bit for bit the energy of the package's own System there, on the same platform and thread
count.  Where OpenMM does not load the plugin, the failure is OpenMM's message naming the force's
type, as docs/model.md says."""

import json
import subprocess
import sys
import textwrap

import openmm
import pytest

from omm_coreshell import Run, build_system, replace, scene_from_dict
from omm_coreshell.model import plugin

pytestmark = pytest.mark.skipif(not plugin.AVAILABLE, reason=plugin.REASON or "plugin unavailable")

SMALL = {
    "shell": {"R0": 4.0, "L0": 10.0, "plasticity": "softening"},
    "core": {"R_in": 3.0},
    "walls": {"v": -0.05, "target": 0.97},
    "run": {
        "steps": 300,
        "report_interval": 100,
        "trajectory_interval": 300,
        "checkpoint_interval": 300,
        "forces": "plugin",
        "platform": "CPU",
        "threads": 1,
    },
}

# Run by a fresh interpreter: plain OpenMM only.
PLAIN = textwrap.dedent(
    """
    import json, re, sys
    import openmm
    text = open(sys.argv[1]).read()
    system = openmm.XmlSerializer.deserialize(text)
    state = openmm.XmlSerializer.deserialize(open(sys.argv[2]).read())
    out = {"xml_types": sorted(set(re.findall(r'<Force [^>]*type="(\\w+)"', text)))}
    for name, props in (("Reference", {}), ("CPU", {"Threads": "1"})):
        context = openmm.Context(system, openmm.VerletIntegrator(0.001),
                                 openmm.Platform.getPlatformByName(name), props)
        context.setState(state)
        out[name] = context.getState(getEnergy=True).getPotentialEnergy()._value
        out[name + "_groups"] = [context.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value
                                 for g in range(8)]
    out["imported"] = sorted(m for m in sys.modules if m.startswith("omm_coreshell"))
    print(json.dumps(out))
    """
)


def _energies(system, state, platform, threads):
    props = {"Threads": str(threads)} if platform == "CPU" else {}
    plat = openmm.Platform.getPlatformByName(platform)
    ctx = openmm.Context(system, openmm.VerletIntegrator(0.001), plat, props)
    ctx.setState(state)  # positions and the global parameters (the moving wall's position)
    total = ctx.getState(getEnergy=True).getPotentialEnergy()._value
    groups = [ctx.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value for g in range(8)]
    return total, groups


def test_plain_openmm_reads_system_xml_with_the_runs_energy(tmp_path):
    out = Run(scene_from_dict(SMALL), tmp_path / "run", progress=False).run()
    result = subprocess.run(
        [sys.executable, "-c", PLAIN, str(out / "system.xml"), str(out / "state.xml")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=True,
    )
    got = json.loads(result.stdout)
    assert got["imported"] == []  # the subprocess never imported the package
    assert "OmmCoreShellForce" in got["xml_types"]  # the compiled force, not the Custom forces
    # the package's own System at state.xml's positions, on the same platforms and thread count
    state = openmm.XmlSerializer.deserialize((out / "state.xml").read_text())
    built = build_system(scene_from_dict(SMALL))
    for name, threads in (("Reference", 1), ("CPU", 1)):
        total, groups = _energies(built.system, state, name, threads)
        assert total > 0 and sum(g != 0 for g in groups) >= 3
        assert got[name] == total, name
        assert got[name + "_groups"] == groups, name


def test_without_the_plugin_openmm_names_the_force_type(tmp_path):
    out = tmp_path / "run"
    Run(replace(scene_from_dict(SMALL), **{"run.steps": 100}), out, progress=False).run()
    empty = tmp_path / "no_plugins"
    empty.mkdir()
    code = "import openmm, sys; openmm.XmlSerializer.deserialize(open(sys.argv[1]).read())"
    result = subprocess.run(
        [sys.executable, "-c", code, str(out / "system.xml")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "OPENMM_PLUGIN_DIR": str(empty)},
    )
    assert result.returncode != 0
    assert "There is no serialization proxy registered for type 'OmmCoreShellForce'" in result.stderr
