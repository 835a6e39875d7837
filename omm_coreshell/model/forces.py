"""The pure builder: a Scene in; an OpenMM System, Topology and positions out.

No Context is created here.  Every energy term sits in its own force group
(``GROUPS``), and every global parameter carries a namespace (``shell_``,
``wca_``, ``core_``, ``wall_``, ``clamp_``) so that it can be read or changed
in a live Context with ``context.setParameter``.  A scene without a core,
walls, excluded volume or plasticity gets no force (and no expression branch)
for it.

Energies (reduced units, theta in radians):

- stretching, per nearest-neighbour bond:  ``E = ks (r - r0)^2 / 2``
- bending, per triple along a lattice line, ``d = theta - theta0``:
  ``E = kb d^2 / 2``; with ``plasticity = "softening"`` the stiffness halves
  beyond the yield angle ``d_y`` while the torque stays continuous:
  ``E = kb (d^2/2 - max(0, |d| - d_y)^2 / 4)``, which equals
  ``kb d_y^2/2 + kb d_y (|d| - d_y) + (kb/2) (|d| - d_y)^2 / 2`` beyond yield;
  with ``plasticity = "torque_halved"`` (the study's words read literally) the
  torque itself halves at the yield angle, ``-kb d`` below it and ``-(kb/2) d``
  beyond (a step of the torque): ``E = kb d^2/2`` for ``|d| <= d_y``,
  ``kb (d^2 + d_y^2)/4`` beyond (continuous energy).
- excluded volume (WCA) between non-bonded beads, ``s6 = (sigma/r)^6``:
  ``E = eps (4 s6 (s6 - 1) + 1)`` for ``r < 2^(1/6) sigma``.
- core: the same WCA form on ``d = sqrt(x^2 + y^2) - R_in``.
- end walls: the same WCA form on ``d = z - z_fixed`` and ``d = z_moving - z``.

How the stretching, bending, core and wall terms are computed (the backend)
is chosen here alone, by :func:`uses_plugin` from ``run.forces`` and
``run.platform``: the compiled shell force of plugin/ (one ``ShellForce`` per
term, :mod:`omm_coreshell.model.plugin`; compiled and multithreaded on the CPU
platform; it has kernels for :data:`PLUGIN_PLATFORMS` only) or OpenMM's Custom
forces (expressions, compiled into device kernels on GPU platforms,
single-threaded Reference kernels on the CPU platform; the bending a
CustomCompoundBondForce on :data:`COMPOUND_BEND_PLATFORMS`).  Both have the
same energies, force groups, force names and global parameters.  The excluded
volume (WCA) is a ShellForce over a Verlet list where the compiled force is
used, a CustomNonbondedForce otherwise.  The BuiltSystem records the platform
it was built for; :func:`platform_mismatch` says on which platforms its forces are not the
right ones.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass, field

import numpy as np
import openmm
from openmm import app

from . import plugin
from .lattice import ShellLattice, angles_of, distances_of
from .scene import WCA_RANGE, Scene

__all__ = [
    "GROUPS",
    "BuiltSystem",
    "build_system",
    "lattice_of",
    "bending_expression",
    "bending_compound_expression",
    "wca_expression",
    "uses_plugin",
    "platform_mismatch",
    "PLUGIN_PLATFORMS",
    "COMPOUND_BEND_PLATFORMS",
]

#: Force group of each energy term.
GROUPS = {"stretch": 0, "bend": 1, "wca": 2, "core": 3, "wall_fixed": 4, "wall_moving": 5, "clamp": 6}

_RANGE = repr(WCA_RANGE)


def wca_expression(distance: str, eps: str, sigma: str) -> str:
    """WCA energy on ``distance``, zero beyond 2^(1/6) sigma (the step keeps walls exact at their range).

    Parameters
    ----------
    distance : str
        Expression of the distance (e.g. ``"z - wall_fixed_z"``).
    eps : str
        Name (or expression) of the energy scale.
    sigma : str
        Name (or expression) of the length scale.

    Returns
    -------
    str
        An OpenMM custom-force energy expression (with the helper variables wca_s6 and wca_d).
    """
    return (
        f"step({_RANGE}*{sigma} - wca_d) * {eps} * (4*wca_s6*(wca_s6 - 1) + 1);"
        f" wca_s6 = ({sigma}/wca_d)^6; wca_d = {distance}"
    )


def bending_expression(plasticity: str) -> str:
    """CustomAngleForce energy for the plasticity model.

    Parameters
    ----------
    plasticity : str
        "none", "softening", "permanent_set" or "torque_halved".

    Returns
    -------
    str
        The energy expression in theta, with the per-angle parameter theta0 and the global parameters
        shell_kb and (except "none") shell_yield (radians).

    Raises
    ------
    ValueError
        For an unknown plasticity.
    """
    if plasticity == "none":
        return "0.5*shell_kb*(theta - theta0)^2"
    if plasticity == "softening":
        return "shell_kb*(0.5*bend_d^2 - 0.25*max(0, abs(bend_d) - shell_yield)^2); bend_d = theta - theta0"
    if plasticity == "permanent_set":
        # Elastic-perfectly-plastic loading curve (torque capped at kb*yield); plasticity.py's updater
        # moves theta0 so that the set is permanent.
        return "shell_kb*(0.5*bend_d^2 - 0.5*max(0, abs(bend_d) - shell_yield)^2); bend_d = theta - theta0"
    if plasticity == "torque_halved":
        # torque -kb d below the yield angle, -(kb/2) d beyond: the energy is its integral,
        # kb d^2/2 inside, kb (d^2 + d_y^2)/4 beyond (continuous at |d| = d_y, the torque steps)
        return (
            "shell_kb*(0.5*bend_d^2 - 0.25*step(abs(bend_d) - shell_yield)*(bend_d^2 - shell_yield^2));"
            " bend_d = theta - theta0"
        )
    raise ValueError(f"unknown plasticity {plasticity!r}")


#: Platforms on which the Custom bending is a CustomCompoundBondForce with the angle from atan2
#: (:func:`bending_compound_expression`): their angle kernels (CustomAngleForce included) take theta
#: from the acos of the cosine, which in single and mixed precision reads every angle within ~3e-4
#: rad of straight as exactly pi and gives it no torque.  Reference and CPU keep the
#: CustomAngleForce (double precision, exact there).
COMPOUND_BEND_PLATFORMS = ("CUDA", "OpenCL", "HIP")

#: The angle of the triple (p1, p2, p3) at p2, theta = atan2(|a x b|, a.b) with a = p1 - p2 and
#: b = p3 - p2, in [0, pi] like OpenMM's.  The 1e-30 under the root (|a x b|^2 of an angle 1e-15 rad
#: from straight) keeps the gradient finite (zero) at an exactly straight or folded triple.
ATAN2_ANGLE = (
    "theta = atan2(sqrt(bend_cx^2 + bend_cy^2 + bend_cz^2 + 1e-30),"
    " bend_ax*bend_bx + bend_ay*bend_by + bend_az*bend_bz);"
    " bend_cx = bend_ay*bend_bz - bend_az*bend_by;"
    " bend_cy = bend_az*bend_bx - bend_ax*bend_bz;"
    " bend_cz = bend_ax*bend_by - bend_ay*bend_bx;"
    " bend_ax = x1 - x2; bend_ay = y1 - y2; bend_az = z1 - z2;"
    " bend_bx = x3 - x2; bend_by = y3 - y2; bend_bz = z3 - z2"
)


def bending_compound_expression(plasticity: str) -> str:
    """CustomCompoundBondForce energy (3 particles, the vertex second) for the plasticity model.

    Parameters
    ----------
    plasticity : str
        As for :func:`bending_expression`.

    Returns
    -------
    str
        :func:`bending_expression`'s energy in theta, with theta defined by :data:`ATAN2_ANGLE`.
    """
    return f"{bending_expression(plasticity)}; {ATAN2_ANGLE}"


def _bending_force(scene: Scene, triples: np.ndarray, theta0: np.ndarray, params: dict) -> openmm.Force:
    """The Custom bending force of ``scene``: per triple (a, b, c) (vertex b) the energy of
    :func:`bending_expression`, per-triple parameter theta0, global parameters ``params``.  A
    CustomCompoundBondForce with the atan2 angle on GPU platforms (``run.platform`` in
    :data:`COMPOUND_BEND_PLATFORMS`), a CustomAngleForce on Reference and CPU."""
    plasticity = scene.shell.plasticity
    compound = scene.run.platform in COMPOUND_BEND_PLATFORMS
    if compound:
        force = openmm.CustomCompoundBondForce(3, bending_compound_expression(plasticity))
        force.addPerBondParameter("theta0")
        add = force.addBond
    else:
        force = openmm.CustomAngleForce(bending_expression(plasticity))
        force.addPerAngleParameter("theta0")

        def add(particles, values):
            force.addAngle(*particles, values)

    for name, value in params.items():
        force.addGlobalParameter(name, value)
    for abc, t0 in zip(np.asarray(triples).tolist(), np.asarray(theta0, dtype=float).tolist()):
        add(abc, [t0])
    return force


def lattice_of(scene: Scene) -> ShellLattice:
    """The lattice of the scene's shell.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    ShellLattice
        N = shell.n_per_ring beads per ring, M = shell.n_rings rings, radius shell.R0, spacing shell.a0.
    """
    s = scene.shell
    return ShellLattice(n_per_ring=s.n_per_ring, n_rings=s.n_rings, R0=s.R0, a0=s.a0)


@dataclass
class BuiltSystem:
    """What the builder returns.

    Parameters
    ----------
    system : openmm.System
        The System.
    topology : openmm.app.Topology
        One residue per ring, bonds included.
    positions : ndarray, shape (n_beads, 3)
        The built bead positions, in sigma (= nm).
    lattice : ShellLattice
        The shell's lattice.
    scene : Scene
        The scene built.
    groups : dict, default {}
        Name -> force group, only for the terms this scene has.
    wall_z0 : tuple of float, optional
        Initial z of the fixed and the moving wall, in sigma; None without walls.
    rest_lengths : ndarray, shape (n_bonds,), optional
        Bond rest lengths, in sigma.
    rest_angles : ndarray, shape (n_angles,), optional
        Rest angles, in radians.
    compiled : bool, default False
        Whether the bonded and external terms are the compiled shell force (run.forces,
        :func:`uses_plugin`) rather than OpenMM's Custom forces.
    platform : str, default "CPU"
        The platform it was built for (the scene's ``run.platform``): its forces are the ones
        :func:`uses_plugin` and the bending's form chose there; :func:`platform_mismatch` says where
        else they are right.
    """

    system: openmm.System
    topology: app.Topology
    positions: np.ndarray
    lattice: ShellLattice
    scene: Scene
    groups: dict = field(default_factory=dict)
    wall_z0: tuple | None = None
    rest_lengths: np.ndarray | None = None
    rest_angles: np.ndarray | None = None
    compiled: bool = False
    platform: str = "CPU"

    @property
    def wall_offset(self) -> float:
        """Wall separation minus L: the two walls' ranges."""
        return 2 * self.scene.walls.range

    def wall_length(self, wall_moving_z: float) -> float:
        """L for a moving-wall position: the wall separation minus its initial offset.

        Parameters
        ----------
        wall_moving_z : float
            z of the moving wall, in sigma.

        Returns
        -------
        float
            L in sigma (the built length at the walls' initial positions).
        """
        return wall_moving_z - self.wall_z0[0] - self.wall_offset


_BASE36 = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"


def bead_name(i: int) -> str:
    """The atom name of bead ``i`` of a ring: "C" and ``i`` in base 36 (C0 ... CZ, C10 ... CZZZ).

    Unique within the ring and at most 4 characters (a PDB atom name's width) for rings of up to 36^3
    beads.

    Parameters
    ----------
    i : int
        The bead's position in its ring, 0-based.

    Returns
    -------
    str
        The atom name.

    Raises
    ------
    ValueError
        If ``i`` needs more than 3 base-36 digits.
    """
    digits = ""
    while True:
        i, d = divmod(i, 36)
        digits = _BASE36[d] + digits
        if i == 0:
            break
    if len(digits) > 3:
        raise ValueError(f"a ring of more than {36**3} beads has no 4-character atom names")
    return "C" + digits


def _topology(lattice: ShellLattice) -> app.Topology:
    top = app.Topology()
    chain = top.addChain("A")
    atoms = []
    # One residue per ring; each bead its own name, since PDB readers (OpenMM's) keep one atom per
    # name in a residue.
    names = [bead_name(i) for i in range(lattice.n_per_ring)]
    for j in range(lattice.n_rings):
        res = top.addResidue("SHL", chain, id=str(j + 1))
        # Written as carbon so that viewers draw the beads; the System's masses are the scene's.
        atoms.extend(top.addAtom(name, app.element.carbon, res) for name in names)
    for a, b in lattice.bonds:
        top.addBond(atoms[a], atoms[b])
    return top


def build_system(scene: Scene) -> BuiltSystem:
    """Build the System of ``scene``: see the module docstring for the energies.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    BuiltSystem
        The System, Topology, positions and what goes with them; no Context is made.
    """
    # A large shell makes millions of short-lived Python objects (Topology atoms and bonds, argument
    # lists); the cyclic collector's passes over them cost 20-30% of the build at 3e5 beads and free
    # nothing (scripts/bench_scaling.py).
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _build_system(scene)
    finally:
        if enabled:
            gc.enable()


#: The platforms the compiled shell force (and its ShellIntegrator) has kernels for.
PLUGIN_PLATFORMS = ("Reference", "CPU")


def uses_plugin(scene: Scene) -> bool:
    """Whether ``scene``'s System gets the compiled shell force: the one place the backend is chosen.

    From run.forces and run.platform: "custom" never; "auto" on :data:`PLUGIN_PLATFORMS` where the
    compiled force is built (warning once where it is not), never on GPU platforms, where the Custom
    forces are compiled into device kernels; "plugin" on :data:`PLUGIN_PLATFORMS` (an error where it
    is not built, or on another platform).  :func:`build_system` builds the forces and
    :func:`omm_coreshell.run.platform.make_integrator` picks the integrator by it.

    Parameters
    ----------
    scene : Scene
        The scene (its run.forces and run.platform).

    Returns
    -------
    bool
        True if the compiled shell force is used.

    Raises
    ------
    omm_coreshell.model.plugin.PluginUnavailable
        With run.forces = "plugin" where the compiled force is not built (naming the reason) or
        run.platform is not one of :data:`PLUGIN_PLATFORMS`.
    """
    mode, platform = scene.run.forces, scene.run.platform
    if mode == "custom":
        return False
    if platform not in PLUGIN_PLATFORMS:
        if mode == "plugin":
            raise plugin.PluginUnavailable(
                f"run.forces = 'plugin': the compiled shell force has kernels for "
                f"{' and '.join(PLUGIN_PLATFORMS)} only, not {platform}; use run.forces = 'auto' "
                "(the Custom forces there) or another platform"
            )
        return False
    if mode == "plugin":
        plugin.require()
        return True
    return plugin.available()


def platform_mismatch(built: BuiltSystem, platform: str) -> str | None:
    """Why ``built``'s forces are not the right ones on ``platform``; None where they are.

    The compiled shell force runs on :data:`PLUGIN_PLATFORMS` only; a Custom bending built as a
    CustomAngleForce (for Reference or CPU) is wrong on :data:`COMPOUND_BEND_PLATFORMS`, whose angle
    kernels give near-straight triples no torque in single and mixed precision.  Custom forces built
    for a GPU platform are right everywhere.

    Parameters
    ----------
    built : BuiltSystem
        The built System (its ``platform`` and ``compiled``).
    platform : str
        The platform's name.

    Returns
    -------
    str or None
        The reason, naming both platforms and what to do, or None.
    """
    if built.compiled and platform not in PLUGIN_PLATFORMS:
        why = f"the compiled shell force has kernels for {' and '.join(PLUGIN_PLATFORMS)} only"
    elif (
        not built.compiled
        and platform in COMPOUND_BEND_PLATFORMS
        and built.platform not in COMPOUND_BEND_PLATFORMS
    ):
        why = (
            "its bending is a CustomAngleForce, whose angle on GPU platforms gives near-straight "
            "triples no torque in single and mixed precision"
        )
    else:
        return None
    return (
        f"this System was built for the {built.platform} platform and cannot run on {platform}: {why}; "
        f"build it for {platform} (build_system(on_platform(scene, {platform!r})), or the scene's "
        f"run.platform = {platform!r})"
    )


def _build_system(scene: Scene) -> BuiltSystem:
    s = scene.shell
    compiled = uses_plugin(scene)
    lattice = lattice_of(scene)
    pos = lattice.positions()
    system = openmm.System()
    for _ in range(lattice.n_beads):
        system.addParticle(scene.dynamics.mass)
    groups = {}

    # Stretching
    bonds = lattice.bonds
    r0 = distances_of(pos, bonds)
    if compiled:
        stretch = plugin.make_force("stretch", bonds, r0, {"shell_ks": s.ks})
    else:
        stretch = openmm.CustomBondForce("0.5*shell_ks*(r - r0)^2")
        stretch.addGlobalParameter("shell_ks", s.ks)
        stretch.addPerBondParameter("r0")
        for (a, b), r in zip(bonds.tolist(), r0.tolist()):
            stretch.addBond(a, b, [r])
    _add(system, stretch, "stretch", groups)

    # Bending
    triples = lattice.angles
    theta0 = angles_of(pos, triples) if s.rest_angles == "geometric" else lattice.study_rest_angles()
    bend_params = {"shell_kb": s.bending_stiffness}
    if s.plasticity != "none":
        bend_params["shell_yield"] = np.deg2rad(s.yield_angle)
    if compiled:
        bend = plugin.make_force("bend", triples, theta0, bend_params, s.plasticity)
    else:
        bend = _bending_force(scene, triples, theta0, bend_params)
    _add(system, bend, "bend", groups)

    # Excluded volume between non-bonded beads
    if s.excluded_volume:
        if compiled:
            wca = plugin.make_force(
                "wca",
                np.arange(lattice.n_beads)[:, None],
                np.full(lattice.n_beads, s.wca_sigma),
                {"wca_eps": s.wca_epsilon},
                exclusions=bonds,
            )
        else:
            wca = openmm.CustomNonbondedForce(
                f"wca_eps*(4*wca_s6*(wca_s6 - 1) + 1); wca_s6 = ({s.wca_sigma!r}/r)^6"
            )
            wca.addGlobalParameter("wca_eps", s.wca_epsilon)
            wca.setNonbondedMethod(openmm.CustomNonbondedForce.CutoffNonPeriodic)
            wca.setCutoffDistance(WCA_RANGE * s.wca_sigma)
            for _ in range(lattice.n_beads):
                wca.addParticle([])
            wca.createExclusionsFromBonds(bonds.tolist(), 1)
        _add(system, wca, "wca", groups)

    # Rigid core
    if scene.core is not None:
        c = scene.core
        core_params = {"core_radius": c.R_in, "core_eps": c.epsilon, "core_sigma": c.sigma}
        distance = "sqrt(x*x + y*y) - core_radius"
        core = _external("core", distance, "core", core_params, lattice.n_beads, compiled)
        _add(system, core, "core", groups)

    # End walls
    wall_z0 = None
    if scene.walls is not None:
        w = scene.walls
        wall_z0 = (-w.range, lattice.length + w.range)
        for name, distance, z0 in (
            ("wall_fixed", "z - wall_fixed_z", wall_z0[0]),
            ("wall_moving", "wall_moving_z - z", wall_z0[1]),
        ):
            wall_params = {f"{name}_z": z0, "wall_eps": w.epsilon, "wall_sigma": w.sigma}
            wall = _external(name, distance, "wall", wall_params, lattice.n_beads, compiled)
            _add(system, wall, name, groups)
        if w.ends == "clamped":
            clamp = openmm.CustomExternalForce("0.5*clamp_k*((x - x0)^2 + (y - y0)^2)")
            clamp.addGlobalParameter("clamp_k", w.clamp_k)
            clamp.addPerParticleParameter("x0")
            clamp.addPerParticleParameter("y0")
            for i in np.concatenate(lattice.end_rings).tolist():
                clamp.addParticle(i, [pos[i, 0], pos[i, 1]])
            _add(system, clamp, "clamp", groups)

    return BuiltSystem(
        system=system,
        topology=_topology(lattice),
        positions=pos,
        lattice=lattice,
        scene=scene,
        groups=groups,
        wall_z0=wall_z0,
        rest_lengths=r0,
        rest_angles=theta0,
        compiled=compiled,
        platform=scene.run.platform,
    )


def _external(
    term: str, distance: str, prefix: str, params: dict, n_beads: int, compiled: bool
) -> openmm.Force:
    """The core or a wall: the WCA form on ``distance`` for every bead, with the global parameters
    ``params`` (``{prefix}_eps`` and ``{prefix}_sigma`` among them), compiled or Custom."""
    if compiled:
        return plugin.make_force(term, np.arange(n_beads), None, params)
    force = openmm.CustomExternalForce(wca_expression(distance, f"{prefix}_eps", f"{prefix}_sigma"))
    for name, value in params.items():
        force.addGlobalParameter(name, value)
    _add_all_particles(force, n_beads)
    return force


def _add(system: openmm.System, force: openmm.Force, name: str, groups: dict) -> None:
    force.setForceGroup(GROUPS[name])
    force.setName(name)
    system.addForce(force)
    groups[name] = GROUPS[name]


def _add_all_particles(force: openmm.CustomExternalForce, n: int) -> None:
    for i in range(n):
        force.addParticle(i, [])
