"""The compiled shell force (plugin/, built by pip with the package): is it there, and making its forces.

The C++ class ``OmmCoreShell::ShellForce`` (plugin/openmmapi/include/ShellForce.h) computes one
energy term of the model (one of :data:`KINDS`: stretch, bend, core, wall_fixed, wall_moving or
wca) with the same energies, global parameter names, force groups and names as the Custom forces of
:mod:`omm_coreshell.model.forces`, compiled and multithreaded (the CPU platform's "Threads");
``ShellIntegrator`` is LangevinMiddleIntegrator's scheme with counter-based noise.  They are an
OpenMM plugin in OpenMM's own layout: an API library, kernels for the Reference and CPU platforms
registered through a KernelFactory (:data:`KERNELS`) from a library in OpenMM's plugins directory
(:func:`plugin_library`, loaded by ``import openmm``), and XML serialization proxies.

pip builds it when the package is installed (CMake, SWIG, a C++ compiler), against the exact OpenMM
that the package then requires.  Where it could not be built, was built against another OpenMM than
the one imported (warned at import, naming what to install) or its kernels are not loaded,
:data:`AVAILABLE` is False, :data:`REASON` says why, and the builder falls back to the Custom forces
(``run.forces = "auto"``).
"""

from __future__ import annotations

import logging
import os
import warnings

import numpy as np
import openmm

__all__ = [
    "AVAILABLE",
    "REASON",
    "KINDS",
    "KERNELS",
    "plugin_library",
    "available",
    "reason",
    "require",
    "make_force",
    "make_integrator",
    "is_shell_force",
    "is_shell_integrator",
    "as_shell_force",
    "PluginUnavailable",
]

log = logging.getLogger(__name__)

#: The term kinds of the compiled force, by the package's force names.
KINDS = ("stretch", "bend", "core", "wall_fixed", "wall_moving", "wca")


class PluginUnavailable(RuntimeError):
    """run.forces = "plugin" where the compiled shell force cannot be used."""


#: The kernel names the plugin registers (plugin/openmmapi/include/ShellKernels.h).
KERNELS = ("CalcShellForce", "IntegrateShellStep")


def _mismatch(built: str) -> str:
    """What to do where the plugin was built against OpenMM ``built`` but another is imported."""
    return (
        f"the compiled shell force was built against OpenMM {built}, but OpenMM {openmm.__version__} is "
        f"imported (an OpenMM plugin loads only with the OpenMM it was compiled against); install that "
        f"OpenMM: pip install openmm=={built} (conda: conda install -c conda-forge openmm={built}), "
        "or rebuild omm_coreshell against this one from its source tree: "
        "pip install --no-build-isolation --force-reinstall --no-deps ."
    )


def plugin_library() -> str | None:
    """Where the plugin's kernel library is: OpenMM's plugins directory (None where it is not built).

    ``import openmm`` loads every library of that directory, so a System holding a ShellForce is read
    and run by plain OpenMM (see docs/model.md, "system.xml").

    Returns
    -------
    str or None
        The path of libOmmCoreShellReference.so.
    """
    try:
        from . import shellforce_build
    except ImportError:
        return None
    name = getattr(shellforce_build, "PLUGIN_LIBRARY", None)
    return os.path.join(openmm.version.openmm_library_path, "plugins", name) if name else None


def _register_kernels(path: str) -> str:
    """Make sure the kernel library at ``path`` is loaded (by ``import openmm`` or here); "" or why not."""
    loaded = {os.path.realpath(p) for p in getattr(openmm, "pluginLoadedLibNames", ())}
    if os.path.realpath(path) not in loaded:
        failures = [f for f in openmm.Platform.getPluginLoadFailures() if os.path.basename(path) in f]
        if failures:
            return f"OpenMM could not load the compiled shell force's kernels ({failures[0]})"
        if not os.path.exists(path):
            return (
                f"the compiled shell force's kernel library {path} is missing from OpenMM's plugins "
                "directory (reinstall omm_coreshell)"
            )
        try:  # OPENMM_PLUGIN_DIR points elsewhere: load it from OpenMM's own plugins directory
            openmm.Platform.loadPluginLibrary(path)
        except Exception as exc:
            return f"OpenMM could not load the compiled shell force's kernels from {path} ({exc})"
    if not openmm.Platform.getPlatformByName("Reference").supportsKernels(list(KERNELS)):
        return f"the compiled shell force's kernels are not registered by {path}"
    return ""


def _load():
    try:
        from . import shellforce_build
    except ImportError:
        return None, (
            "the compiled shell force is not built (no omm_coreshell/model/shellforce_build.py: "
            "the install found no C++ compiler or SWIG, or predates it)"
        )
    skipped = getattr(shellforce_build, "SKIPPED", "")
    if skipped:
        return None, f"the compiled shell force is not built ({skipped})"
    if shellforce_build.OPENMM_VERSION != openmm.__version__:
        return None, _mismatch(shellforce_build.OPENMM_VERSION)
    path = plugin_library()
    if path is None:  # a build of an older layout (its shellforce_build.py names no kernel library)
        return None, (
            "the compiled shell force was built by an older omm_coreshell (no kernel library in "
            "OpenMM's plugins directory); rebuild it: pip install -e ."
        )
    why = _register_kernels(path)
    if why:
        return None, why
    try:
        from . import shellforce
    except ImportError as exc:
        return None, f"the compiled shell force cannot be loaded ({exc})"
    try:  # its SWIG runtime must share OpenMM's type table, or a System refuses the force
        system = openmm.System()
        system.addParticle(1.0)
        system.addForce(shellforce.ShellForce("core"))
    except Exception as exc:
        return None, f"the compiled shell force's Python module does not work with this openmm ({exc})"
    return shellforce, ""


_module, REASON = _load()
#: Whether the compiled shell force can be used.
AVAILABLE = _module is not None
_warned = False
if not AVAILABLE and "was built against OpenMM" in REASON:
    # a broken install, not a choice: say it at import, with what to install
    warnings.warn(REASON, RuntimeWarning, stacklevel=2)


def available() -> bool:
    """Whether the compiled shell force can be used (warns once, with the reason, where not).

    Returns
    -------
    bool
        :data:`AVAILABLE`; a RuntimeWarning is issued the first time it is False.
    """
    global _warned
    if not AVAILABLE and not _warned:
        _warned = True
        mismatch = "was built against OpenMM" in REASON  # REASON says what to install
        fix = "" if mismatch else "; reinstall with a C++ compiler: pip install -e ."
        warnings.warn(
            f"{REASON}; the run uses OpenMM's Custom forces, which run single-threaded on the CPU "
            f"platform{fix}",
            RuntimeWarning,
            stacklevel=2,
        )
    return AVAILABLE


def reason() -> str:
    """Why the compiled shell force is unavailable ("" where it is available).

    Returns
    -------
    str
        :data:`REASON`.
    """
    return REASON


def require() -> None:
    """Raise :class:`PluginUnavailable` (naming the reason) unless the compiled shell force can be used."""
    if not AVAILABLE:
        raise PluginUnavailable(
            f"run.forces = 'plugin': {REASON}; reinstall with a C++ compiler and SWIG "
            "(pip install -e .), or set run.forces = 'auto' or 'custom'"
        )


def make_force(
    kind: str, particles, rest=None, parameters: dict | None = None, plasticity: str = "none", exclusions=None
):
    """A ShellForce (an openmm.Force) of ``kind`` holding every term.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    particles : array_like of int, shape (n_terms, k)
        The particles of each term, k = 2 (stretch), 3 (bend) or 1 (core, walls, wca).
    rest : array_like of float, shape (n_terms,), optional
        r0 (sigma), theta0 (radians) or, for "wca", each particle's sigma; zeros where None.
    parameters : dict, optional
        Global parameter name -> default value (the kind's names, see plugin/openmmapi/include/ShellForce.h).
    plasticity : str, default "none"
        For "bend": "none", "softening", "permanent_set" or "torque_halved".
    exclusions : array_like of int, shape (n_pairs, 2), optional
        For "wca": the pairs that do not interact (the stretching bonds).

    Returns
    -------
    ShellForce
        The force, not yet added to a System.

    Raises
    ------
    PluginUnavailable
        If the compiled shell force cannot be used.
    """
    require()
    force = _module.ShellForce(kind, plasticity)
    p = np.ascontiguousarray(particles, dtype=np.int64).reshape(-1)
    n = p.size // force.getParticlesPerTerm()
    r = np.zeros(n) if rest is None else np.ascontiguousarray(rest, dtype=np.float64).reshape(-1)
    force.addTerms(p.tolist(), r)
    if exclusions is not None:
        force.addExclusions(np.ascontiguousarray(exclusions, dtype=np.int64).reshape(-1).tolist())
    for name, value in (parameters or {}).items():
        force.setParameterDefault(name, float(value))
    return force


def make_integrator(temperature: float, friction: float, dt: float, seed: int = 0):
    """The compiled Langevin integrator (``ShellIntegrator``, an openmm.Integrator; Reference and CPU only).

    LangevinMiddleIntegrator's scheme, one threaded pass over the beads per step, with noise that
    depends only on (seed, step count, bead): the same for any thread count, and continued exactly by
    a Context restored from a State (see plugin/openmmapi/include/ShellIntegrator.h).

    Parameters
    ----------
    temperature : float
        Kelvin (OpenMM's units).
    friction : float
        1/ps.
    dt : float
        The time step, ps.
    seed : int, default 0
        The noise's seed; 0 picks a new one when the integrator is bound to a Context.

    Returns
    -------
    ShellIntegrator
        The integrator.

    Raises
    ------
    PluginUnavailable
        If the compiled shell force cannot be used.
    """
    require()
    integrator = _module.ShellIntegrator(float(temperature), float(friction), float(dt))
    integrator.setRandomNumberSeed(int(seed))
    return integrator


def is_shell_integrator(integrator: openmm.Integrator) -> bool:
    """Whether ``integrator`` is the compiled ShellIntegrator.

    Parameters
    ----------
    integrator : openmm.Integrator
        An integrator.

    Returns
    -------
    bool
        True for a ShellIntegrator.
    """
    return AVAILABLE and isinstance(integrator, _module.ShellIntegrator)


def is_shell_force(force: openmm.Force) -> bool:
    """Whether ``force`` (as System.getForce returns it) is a ShellForce.

    Parameters
    ----------
    force : openmm.Force
        A force of a System.

    Returns
    -------
    bool
        True for a ShellForce (always False where the compiled force is unavailable).
    """
    return AVAILABLE and bool(_module.ShellForce.isinstance(force))


def as_shell_force(force: openmm.Force):
    """``force`` as a ShellForce (System.getForce returns a plain openmm.Force for it).

    Parameters
    ----------
    force : openmm.Force
        A ShellForce as System.getForce returns it (:func:`is_shell_force`).

    Returns
    -------
    ShellForce
        The same force, with the ShellForce methods (setRestValues, ...).
    """
    return _module.ShellForce.cast(force)
