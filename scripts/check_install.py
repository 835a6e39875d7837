"""Check an installed omm_coreshell (a wheel, an sdist build or a conda package) from outside the repository.

1. The compiled plugin is there and loads with the OpenMM imported (``plugin.AVAILABLE``), and
   ``import openmm`` loaded its kernel library from OpenMM's plugins directory.
2. ``omm-coreshell run`` runs a small scene (written here, 600 steps, compiled forces on CPU).
3. A Python that never imports omm_coreshell reads the run's system.xml and state.xml with
   ``openmm.XmlSerializer`` and gets the energy the package's own System has there (the same
   number to the last bit, CPU platform, one thread).

Exit status 0 when all three hold, 1 with the reason otherwise.  Used by cibuildwheel's test
(pyproject.toml), the conda recipe's test (recipe/meta.yaml) and by hand:

    python scripts/check_install.py            # in the environment to check, from any folder
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SCENE = """
[shell]
R0 = 4.0
L0 = 10.0
plasticity = "softening"
[core]
R_in = 3.0
[walls]
v = -0.05
target = 0.97
[run]
steps = 600
platform = "CPU"
threads = 1
forces = "plugin"
report_interval = 100
trajectory_interval = 300
checkpoint_interval = 300
"""

PLAIN = """
import json, sys
import openmm
system = openmm.XmlSerializer.deserialize(open(sys.argv[1]).read())
state = openmm.XmlSerializer.deserialize(open(sys.argv[2]).read())
context = openmm.Context(system, openmm.VerletIntegrator(0.001), openmm.Platform.getPlatformByName("CPU"),
                         {"Threads": "1"})
context.setState(state)
print(json.dumps({"energy": context.getState(getEnergy=True).getPotentialEnergy()._value,
                  "imported": sorted(m for m in sys.modules if m.startswith("omm_coreshell")),
                  "openmm": openmm.__version__}))
"""


def fail(message: str) -> None:
    print(f"check_install: FAILED: {message}")
    sys.exit(1)


def main() -> None:
    import openmm

    from omm_coreshell.model import plugin

    if not plugin.AVAILABLE:
        fail(plugin.REASON)
    loaded = [p for p in openmm.pluginLoadedLibNames if Path(p).name == Path(plugin.plugin_library()).name]
    if not loaded:
        fail(f"import openmm did not load {plugin.plugin_library()}")
    print(f"plugin: loaded by import openmm from {loaded[0]} (OpenMM {openmm.__version__})")

    exe = shutil.which("omm-coreshell")
    if exe is None:
        fail("the omm-coreshell command is not on PATH")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "small.toml").write_text(SCENE)
        run = subprocess.run(
            [exe, "run", "small.toml", "--out", "run", "--quiet"], cwd=tmp, capture_output=True, text=True
        )
        if run.returncode != 0:
            fail(f"omm-coreshell run exited {run.returncode}: {run.stderr.strip()[-2000:]}")
        status = json.loads((tmp / "run" / "status.json").read_text())
        if status.get("status") != "finished":
            fail(f"the run did not finish: {status}")
        print(
            f"omm-coreshell run: finished, {len((tmp / 'run' / 'report.csv').read_text().splitlines()) - 1} "
            "report rows"
        )

        system_xml, state_xml = tmp / "run" / "system.xml", tmp / "run" / "state.xml"
        plain = subprocess.run(
            [sys.executable, "-c", PLAIN, str(system_xml), str(state_xml)],
            cwd=tmp,
            capture_output=True,
            text=True,
        )
        if plain.returncode != 0:
            fail(f"plain OpenMM could not read system.xml: {plain.stderr.strip()[-2000:]}")
        got = json.loads(plain.stdout)
        if got["imported"]:
            fail(f"the plain-OpenMM check imported {got['imported']}")
        system = openmm.XmlSerializer.deserialize(system_xml.read_text())
        mine = openmm.Context(
            system, openmm.VerletIntegrator(0.001), openmm.Platform.getPlatformByName("CPU"), {"Threads": "1"}
        )
        mine.setState(openmm.XmlSerializer.deserialize(state_xml.read_text()))
        energy = mine.getState(getEnergy=True).getPotentialEnergy()._value
        if not any(plugin.is_shell_force(f) for f in system.getForces()):
            fail("system.xml holds no compiled ShellForce")
        if got["energy"] != energy:
            fail(f"plain OpenMM's energy {got['energy']!r} differs from the package's {energy!r}")
        print(
            f"system.xml: read by plain OpenMM {got['openmm']} without omm_coreshell, energy {energy!r} "
            "(equal to the package's)"
        )
    print("check_install: OK")


if __name__ == "__main__":
    main()
