"""Prototype: the shell's bonded and external terms as compiled OpenMM forces (compiled_force/shell_force.cpp).

Not part of the package.  ``compiled_system(built)`` returns a copy of ``built.system`` in which
the Custom forces of the stretching, bending, core and wall terms are replaced by compiled ones
(``OpenMM::CustomCPPForceImpl`` subclasses, one per term, in the same force groups and with
the same global parameters); the WCA CustomNonbondedForce is kept.  The library is built on
first use with g++ against the headers and libraries that the openmm pip wheel ships.

A System holding these forces cannot be serialised (no XML proxy): this measures what a
compiled force would give, before anything changes the package's shape.
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import openmm

CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "omm_coreshell" / "compiled_force"
HERE = Path(__file__).resolve().parent / "compiled_force"
OMM = Path(openmm.__file__).resolve().parents[1] / "OpenMM.libs"
KINDS = {"stretch": 0, "bend": 1, "core": 2, "wall_fixed": 3, "wall_moving": 4}


def build_library(force: bool = False) -> Path:
    """Compile shell_force.cpp (once) into ~/.cache/omm_coreshell/compiled_force/; return the library's path."""
    src = HERE / "shell_force.cpp"
    lib = CACHE / "libshellforce.so"
    if force or not lib.exists() or lib.stat().st_mtime < src.stat().st_mtime:
        lib.parent.mkdir(parents=True, exist_ok=True)
        cmd = [
            "g++",
            "-O3",
            "-march=native",
            "-std=c++17",
            "-shared",
            "-fPIC",
            str(src),
            "-o",
            str(lib),
            f"-I{OMM / 'include'}",
            f"-L{OMM / 'lib'}",
            "-lOpenMM",
            f"-Wl,-rpath,{OMM / 'lib'}",
        ]
        subprocess.run(cmd, check=True)
    return lib


_LIB = None


def _lib():
    global _LIB
    if _LIB is None:
        _LIB = ctypes.CDLL(str(build_library()))
        _LIB.shell_add_term.restype = ctypes.c_int
        _LIB.shell_add_term.argtypes = [
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_char_p,
        ]
    return _LIB


def _add(system, kind, atoms, rest, params, soft, group, label):
    atoms = np.ascontiguousarray(atoms, dtype=np.int32)
    rest = np.ascontiguousarray(rest, dtype=np.float64)
    names = b"".join(k.encode() + b"\0" for k, _ in params)
    values = np.array([v for _, v in params], dtype=np.float64)
    _lib().shell_add_term(
        int(system.this),
        kind,
        len(rest),
        atoms.ctypes.data,
        rest.ctypes.data,
        len(params),
        names,
        values.ctypes.data,
        int(soft),
        group,
        label.encode(),
    )


def compiled_system(built, terms=("stretch", "bend", "core", "wall_fixed", "wall_moving")) -> openmm.System:
    """A copy of built.system with ``terms`` computed by compiled forces (same groups and parameters)."""
    scene, lat = built.scene, built.lattice
    system = openmm.System()
    for i in range(built.system.getNumParticles()):
        system.addParticle(built.system.getParticleMass(i))
    for f in built.system.getForces():
        if f.getName() not in terms:
            system.addForce(copy.deepcopy(f))
    sh = scene.shell
    everyone = np.arange(lat.n_beads)
    for term in terms:
        if term not in built.groups:
            continue
        g = built.groups[term]
        if term == "stretch":
            _add(system, 0, lat.bonds.ravel(), built.rest_lengths, [("shell_ks", sh.ks)], False, g, term)
        elif term == "bend":
            soft = sh.plasticity == "softening"
            params = [("shell_kb", sh.bending_stiffness)] + (
                [("shell_yield", math.radians(sh.yield_angle))] if soft else []
            )
            _add(system, 1, lat.angles.ravel(), built.rest_angles, params, soft, g, term)
        elif term == "core":
            c = scene.core
            _add(
                system,
                2,
                everyone,
                np.zeros(lat.n_beads),
                [("core_radius", c.R_in), ("core_eps", c.epsilon), ("core_sigma", c.sigma)],
                False,
                g,
                term,
            )
        else:
            w = scene.walls
            z0 = built.wall_z0[0 if term == "wall_fixed" else 1]
            _add(
                system,
                KINDS[term],
                everyone,
                np.zeros(lat.n_beads),
                [(f"{term}_z", z0), ("wall_eps", w.epsilon), ("wall_sigma", w.sigma)],
                False,
                g,
                term,
            )
    return system
