"""The compiled-force prototype (scripts/compiled_force.py) against the package's Custom forces:
every term's energy and forces at a deformed configuration, on Reference and CPU.  Skips when
g++ cannot build it here."""

import shutil
import sys
from pathlib import Path

import numpy as np
import openmm
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from shells import BASE, deformed  # noqa: E402

from omm_coreshell import build_system, replace, scene_from_dict  # noqa: E402
from omm_coreshell.run.platform import make_integrator  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("g++") is None, reason="g++ is needed to build the prototype")


@pytest.fixture(scope="module")
def compiled_force():
    import compiled_force

    try:
        compiled_force.build_library()
    except Exception as exc:  # a wheel without headers, a compiler that fails
        pytest.skip(f"cannot build the compiled force: {exc}")
    return compiled_force


@pytest.mark.parametrize("platform", ["Reference", "CPU"])
@pytest.mark.parametrize("plasticity", ["softening", "none"])
def test_compiled_terms_match_custom_forces(compiled_force, platform, plasticity):
    built = build_system(replace(scene_from_dict(BASE), **{"shell.plasticity": plasticity}))
    x = deformed(built)
    # triples bent past atan(1/4) = 14.04 degrees take the atan2 branch, the rest the series: both are here
    from omm_coreshell.model.lattice import angles_of

    dev = np.abs(angles_of(x, built.lattice.angles) - built.rest_angles)
    assert (dev > np.deg2rad(14.1)).sum() > 5 and (dev < np.deg2rad(14.0)).sum() > 5
    wall_z = (x[:, 2].min() - 0.3, x[:, 2].max() + 0.3)
    ctxs = []
    for system in (built.system, compiled_force.compiled_system(built)):
        ctx = openmm.Context(
            system, make_integrator(built.scene), openmm.Platform.getPlatformByName(platform)
        )
        ctx.setPositions(x)
        ctx.setParameter("wall_fixed_z", wall_z[0])
        ctx.setParameter("wall_moving_z", wall_z[1])
        ctxs.append(ctx)
    for name, g in built.groups.items():
        e = [c.getState(getEnergy=True, groups={g}).getPotentialEnergy()._value for c in ctxs]
        f = [c.getState(getForces=True, groups={g}).getForces(asNumpy=True)._value for c in ctxs]
        assert e[0] > 0, name
        assert e[1] == pytest.approx(e[0], rel=1e-12), name
        assert np.abs(f[1] - f[0]).max() <= 1e-9 * np.abs(f[0]).max(), name
    # the global parameters reach the compiled force: doubling kb doubles the bending energy
    for c in ctxs:
        c.setParameter("shell_kb", 2 * built.scene.shell.bending_stiffness)
        if plasticity == "softening":
            c.setParameter("shell_yield", 1.0)  # far beyond every deviation: plain harmonic
    e = [c.getState(getEnergy=True, groups={built.groups["bend"]}).getPotentialEnergy()._value for c in ctxs]
    assert e[1] == pytest.approx(e[0], rel=1e-12)
