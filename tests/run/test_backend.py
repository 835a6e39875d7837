"""The backend (compiled shell force or Custom forces) is chosen once, from the platform; a BuiltSystem
records the platform it was built for, and make_context refuses a platform its forces are wrong on."""

import numpy as np
import openmm
import pytest
from shells import BASE, deformed

from omm_coreshell import build_system, make_context, make_integrator, replace, scene_from_dict
from omm_coreshell.model import plugin
from omm_coreshell.model.forces import (
    COMPOUND_BEND_PLATFORMS,
    PLUGIN_PLATFORMS,
    platform_mismatch,
    uses_plugin,
)
from omm_coreshell.run.platform import on_platform

needs_plugin = pytest.mark.skipif(not plugin.AVAILABLE, reason=f"compiled shell force: {plugin.REASON}")


def scene_on(platform, forces="auto"):
    return scene_from_dict({**BASE, "run": {"platform": platform, "forces": forces}})


def bend_force(built):
    return next(f for f in built.system.getForces() if f.getName() == "bend")


@pytest.mark.parametrize("platform", ["Reference", "CPU", "CUDA", "OpenCL", "HIP"])
def test_built_system_records_its_platform_and_backend(platform):
    """The System's forces are those the platform gets: the compiled force on Reference and CPU (where
    built), the Custom forces with the compound (atan2) bend on GPU platforms."""
    built = build_system(scene_on(platform))
    assert built.platform == platform
    assert built.compiled == (platform in PLUGIN_PLATFORMS and plugin.AVAILABLE) == uses_plugin(built.scene)
    bend = bend_force(built)
    if built.compiled:
        assert plugin.is_shell_force(bend)
    elif platform in COMPOUND_BEND_PLATFORMS:
        assert isinstance(bend, openmm.CustomCompoundBondForce)
    else:
        assert isinstance(bend, openmm.CustomAngleForce)
    assert plugin.is_shell_integrator(make_integrator(built.scene)) == built.compiled


@pytest.mark.parametrize("gpu", ["CUDA", "OpenCL", "HIP"])
def test_forces_plugin_on_a_gpu_platform_is_refused_naming_it(gpu):
    """run.forces = "plugin" asks for a kernel the compiled force does not have there: the builder and
    the integrator refuse it alike (before, the builder used the compiled force, copying positions to
    the host every step, and the integrator was OpenMM's)."""
    scene = scene_on(gpu, forces="plugin")
    for make in (build_system, make_integrator):
        with pytest.raises(plugin.PluginUnavailable, match=f"not {gpu}"):
            make(scene)


@needs_plugin
def test_make_context_refuses_a_cpu_system_on_a_gpu_platform():
    """The compiled force built for CPU is refused on every GPU platform, present here or not (the
    check comes before the platform is looked up), with a message that says what to build."""
    built = build_system(scene_on("CPU"))
    assert built.compiled
    for gpu in COMPOUND_BEND_PLATFORMS:
        message = platform_mismatch(built, gpu)
        assert "built for the CPU platform" in message and f"on_platform(scene, {gpu!r})" in message
        with pytest.raises(RuntimeError, match=f"built for the CPU platform and cannot run on {gpu}"):
            make_context(built, gpu)
    for cpu in PLUGIN_PLATFORMS:
        assert platform_mismatch(built, cpu) is None


def test_custom_angle_bend_is_refused_on_a_gpu_but_gpu_forces_run_anywhere():
    """Custom forces built for CPU (a CustomAngleForce bend) are refused on a GPU platform; the Custom
    forces built for a GPU (the compound bend) are right on every platform."""
    custom_cpu = build_system(scene_on("CPU", forces="custom"))
    assert not custom_cpu.compiled
    assert platform_mismatch(custom_cpu, "Reference") is None
    assert "CustomAngleForce" in platform_mismatch(custom_cpu, "OpenCL")
    gpu_built = build_system(scene_on("CUDA"))
    assert all(platform_mismatch(gpu_built, p) is None for p in ("Reference", "CPU", "OpenCL", "HIP"))


def test_a_gpu_system_on_reference_runs_with_its_own_forces_and_openmms_integrator():
    """A System built for CUDA, given a Reference Context: the integrator follows the System (OpenMM's,
    not the ShellIntegrator, which is for the compiled force), and the compound bend's energy and
    forces per group equal those of the same scene built for Reference (an independent build: the
    compiled force or the CustomAngleForce)."""
    gpu_built, ref_built = build_system(scene_on("CUDA")), build_system(scene_on("Reference"))
    x = deformed(ref_built, seed=5)
    ctx_gpu, ctx_ref = make_context(gpu_built, "Reference"), make_context(ref_built)
    assert not plugin.is_shell_integrator(ctx_gpu.getIntegrator())
    assert plugin.is_shell_integrator(ctx_ref.getIntegrator()) == ref_built.compiled
    for c in (ctx_gpu, ctx_ref):
        c.setPositions(x)
    for term, g in ref_built.groups.items():
        a, b = (c.getState(getEnergy=True, getForces=True, groups={g}) for c in (ctx_gpu, ctx_ref))
        assert a.getPotentialEnergy()._value == pytest.approx(b.getPotentialEnergy()._value, rel=1e-9), term
        fa, fb = (s.getForces(asNumpy=True)._value for s in (a, b))
        assert np.abs(fa - fb).max() <= 1e-7 * max(np.abs(fb).max(), 1.0), term


def test_on_platform_rebuild_is_what_the_message_asks_for():
    """The refusal's advice works: the scene moved to the GPU platform builds a System that fits it."""
    cpu_scene = replace(scene_on("CPU"), **{"run.forces": "auto"})
    rebuilt = build_system(on_platform(cpu_scene, "OpenCL"))
    assert rebuilt.platform == "OpenCL" and not rebuilt.compiled
    assert platform_mismatch(rebuilt, "OpenCL") is None
