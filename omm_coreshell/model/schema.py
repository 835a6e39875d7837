"""The scene's schema: the validated, frozen parameters of one simulation, and changes to them.

A scene has the tables ``[shell]``, ``[core]``, ``[walls]``, ``[dynamics]``, ``[run]`` and
``[release]`` (docs/scenes.md lists every key).  ``[core]``, ``[walls]`` and ``[release]`` are
optional: a scene without them gets no force for them.  Everything is in reduced Lennard-Jones
units (sigma, epsilon, m, tau).

``scene_from_dict(d)`` validates a mapping of tables into a :class:`Scene`, ``scene_to_dict``
gives the tables back, ``apply_changes(tables, changes)`` is the one way to change tables by
dotted keys (the sweep's points, the study's sizes and :func:`replace` all go through it).  Files
are :mod:`omm_coreshell.model.scene` (TOML in and out, the Markdown reference of the keys).

Bad input fails at once with a :class:`SceneError` that names the key
(``shell.t``) and the reason.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

__all__ = [
    "SceneError",
    "ShellParams",
    "CoreParams",
    "WallParams",
    "ReleaseParams",
    "DynamicsParams",
    "RunParams",
    "Scene",
    "SECTIONS",
    "GAP",
    "scene_from_dict",
    "scene_to_dict",
    "apply_changes",
    "replace",
]

#: WCA cutoff in units of its sigma: 2**(1/6).
WCA_RANGE = 2.0 ** (1.0 / 6.0)
#: Platforms OpenMM may offer, by name.
PLATFORMS = ("Reference", "CPU", "CUDA", "OpenCL", "HIP")
#: run.forces: how the stretching, bending, core and wall terms are computed.
FORCES = ("auto", "plugin", "custom")
#: The platforms on which core.friction and walls.friction may be nonzero (the ShellIntegrator's).
FRICTION_PLATFORMS = ("Reference", "CPU")
#: The smallest number of rings a shell may have.
MIN_RINGS = 4


#: walls.protocol: how the wall moves.
PROTOCOLS = ("steady", "quasistatic", "adaptive")
#: How a quasistatic increment's state is seeded before it is relaxed.
IMPERFECTIONS = ("random", "thermal")
#: The quasistatic protocol's keys and the values they take when unset.
QUASISTATIC_DEFAULTS = {
    "force_tolerance": 1e-2,
    "increment": 1e-3,
    "min_increment": 1e-6,
    "imperfection": "random",
    "imperfection_size": 1e-3,
    "thermal_steps": 100,
    "stability_check": False,
}
QUASISTATIC_KEYS = tuple(QUASISTATIC_DEFAULTS)
#: The tables of a sweep file (sweep/spec.py): a scene reader names one given where a scene goes.
SWEEP_TABLES = frozenset({"sweep", "base", "axes", "points"})
#: The smallest walls.force_tolerance, in units of ks a0: the forces' rounding in double precision
#: (a 152-bead shell at ks = 2e5 relaxes to 1e-9 in 1e5 evaluations, never to 1e-10; docs/protocols.md).
FORCE_RESOLUTION = 5e-15


class SceneError(ValueError):
    """A scene has an unknown key, a value of the wrong type, or an impossible value."""


def _param(default=dataclasses.MISSING, *, doc: str, unit: str = "", kind: type | tuple = float):
    return field(default=default, metadata={"doc": doc, "unit": unit, "kind": kind})


#: The smallest length (sigma) or time step (tau) a scene may give: below it the bead counts, steps
#: and contact bounds derived from it overflow, and no such scene can be meant.
TINY = 1e-9


def _check(cond: bool, key: str, reason: str) -> None:
    if not cond:
        raise SceneError(f"{key}: {reason}")


class _Section:
    """Type checking shared by every table of a scene."""

    _name = ""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            kind = f.metadata.get("kind", float)
            key = f"{self._name}.{f.name}"
            if value is None:
                continue
            if kind is float:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise SceneError(f"{key}: expected a number, got {value!r}")
                value = float(value)
                _check(math.isfinite(value), key, f"must be finite, got {value}")
                object.__setattr__(self, f.name, value)
            elif kind is int:
                if isinstance(value, bool) or not isinstance(value, int):
                    raise SceneError(f"{key}: expected an integer, got {value!r}")
            elif kind is bool:
                if not isinstance(value, bool):
                    raise SceneError(f"{key}: expected true or false, got {value!r}")
            elif isinstance(kind, tuple):
                _check(value in kind, key, f"must be one of {', '.join(map(repr, kind))}; got {value!r}")
        self._validate()

    def _validate(self):  # pragma: no cover - overridden
        pass


@dataclass(frozen=True)
class ShellParams(_Section):
    """The shell: geometry and material.

    Thickness enters only through ``kb/ks = 3 t^2 / 32`` (the study's mapping);
    give ``t`` or ``kb``, never both.
    """

    _name = "shell"
    R0: float = _param(doc="mid-surface radius", unit="sigma")
    L0: float = _param(
        doc="requested initial length (the built length is the nearest whole number of rings)", unit="sigma"
    )
    a0: float = _param(1.0, doc="mean bead spacing", unit="sigma")
    ks: float = _param(2e5, doc="stretching stiffness", unit="epsilon/sigma^2")
    t: float | None = _param(None, doc="thickness; kb = 3 t^2 ks / 32", unit="sigma")
    kb: float | None = _param(None, doc="bending stiffness (instead of t)", unit="epsilon/rad^2")
    plasticity: str = _param(
        "none",
        doc="'none', 'softening' (the study's: kb halved beyond the yield angle, the torque "
        "continuous), 'torque_halved' (the study's words read literally: the torque -kb d halves "
        "to -(kb/2) d beyond the yield angle, a step) "
        "or 'permanent_set' (history-dependent: the rest angle follows beyond yield; "
        "see plasticity.py)",
        kind=("none", "softening", "permanent_set", "torque_halved"),
    )
    yield_angle: float = _param(10.0, doc="yield angle |theta - theta0|", unit="degrees")
    rest_angles: str = _param(
        "geometric",
        doc="'geometric' (from the built lattice: zero energy undeformed) "
        "or 'study' (pi along the length, (2 pi R - 2)/(2 pi R) pi around the ring)",
        kind=("geometric", "study"),
    )
    excluded_volume: bool = _param(True, doc="WCA repulsion between non-bonded beads", kind=bool)
    wca_epsilon: float = _param(1.0, doc="WCA energy scale between beads", unit="epsilon")
    wca_sigma: float = _param(1.0, doc="WCA length scale between beads (cutoff 2^(1/6) of it)", unit="sigma")

    def _validate(self):
        _check(self.R0 > 0, "shell.R0", f"must be positive, got {self.R0}")
        _check(self.a0 >= TINY, "shell.a0", f"must be positive (at least {TINY:g} sigma), got {self.a0}")
        _check(
            round(2 * math.pi * self.R0 / self.a0) >= 6,
            "shell.R0",
            f"a ring of radius {self.R0} holds fewer than 6 beads of spacing a0 = {self.a0}",
        )
        min_len = (MIN_RINGS - 1) * self.a0 * math.sqrt(3) / 2
        _check(
            self.L0 >= min_len,
            "shell.L0",
            f"must be at least {MIN_RINGS} rings long ({min_len:.3g} sigma), got {self.L0}",
        )
        _check(self.ks > 0, "shell.ks", f"must be positive, got {self.ks}")
        if self.t is not None and self.kb is not None:
            raise SceneError(
                "shell.t, shell.kb: give the thickness t or the bending stiffness kb, never both"
            )
        if self.t is None and self.kb is None:
            object.__setattr__(self, "t", 0.23)
        if self.t is not None:
            _check(self.t > 0, "shell.t", f"must be positive, got {self.t}")
        else:
            _check(self.kb > 0, "shell.kb", f"must be positive, got {self.kb}")
        _check(
            0 < self.yield_angle < 180,
            "shell.yield_angle",
            f"must lie in (0, 180) degrees, got {self.yield_angle}",
        )
        _check(self.wca_epsilon > 0, "shell.wca_epsilon", f"must be positive, got {self.wca_epsilon}")
        _check(
            self.wca_sigma >= TINY,
            "shell.wca_sigma",
            f"must be positive (at least {TINY:g} sigma), got {self.wca_sigma}",
        )

    # Derived quantities -------------------------------------------------
    @property
    def bending_stiffness(self) -> float:
        """kb in epsilon/rad^2, from t when t is given."""
        return self.kb if self.kb is not None else 3.0 * self.t**2 * self.ks / 32.0

    @property
    def thickness(self) -> float:
        """t in sigma, from kb when kb is given."""
        return self.t if self.t is not None else math.sqrt(32.0 * self.kb / (3.0 * self.ks))

    @property
    def n_per_ring(self) -> int:
        """Beads per ring, N = round(2 pi R0 / a0)."""
        return int(round(2 * math.pi * self.R0 / self.a0))

    @property
    def ring_spacing(self) -> float:
        """Axial distance between consecutive rings, a0 sqrt(3)/2, in sigma."""
        return self.a0 * math.sqrt(3) / 2

    @property
    def n_rings(self) -> int:
        """Number of rings, M = round(L0 / ring_spacing) + 1."""
        return int(round(self.L0 / self.ring_spacing)) + 1

    @property
    def length(self) -> float:
        """Built length: the axial distance between the two end rings."""
        return (self.n_rings - 1) * self.ring_spacing

    @property
    def n_beads(self) -> int:
        """Number of beads, N*M."""
        return self.n_per_ring * self.n_rings


@dataclass(frozen=True)
class CoreParams(_Section):
    """A rigid coaxial cylinder of radius R_in inside the shell, frictionless by default.

    The wall is WCA-like on d = r - R_in, with length scale ``sigma``: it
    acts only for d < 2^(1/6) sigma, so an undeformed shell whose gap
    R0 - R_in exceeds that range feels no force.  ``friction`` > 0 adds
    Coulomb friction (tangential force at most friction times the normal
    force), computed by the compiled ShellIntegrator (docs/model.md, "Friction").
    """

    _name = "core"
    R_in: float = _param(doc="core radius", unit="sigma")
    epsilon: float = _param(1.0, doc="core wall energy scale", unit="epsilon")
    sigma: float = _param(0.5, doc="core wall length scale (range 2^(1/6) sigma)", unit="sigma")
    friction: float = _param(
        0.0,
        doc="coefficient of Coulomb friction between the shell and the core (0: none; Reference and "
        "CPU platforms only)",
    )

    def _validate(self):
        _check(self.R_in > 0, "core.R_in", f"must be positive, got {self.R_in}")
        _check(self.epsilon > 0, "core.epsilon", f"must be positive, got {self.epsilon}")
        _check(
            self.sigma >= TINY, "core.sigma", f"must be positive (at least {TINY:g} sigma), got {self.sigma}"
        )
        _check(self.friction >= 0, "core.friction", f"must be >= 0, got {self.friction}")

    @property
    def range(self) -> float:
        """Range of the core wall, 2^(1/6) sigma, in sigma (the force acts for r - R_in below it)."""
        return WCA_RANGE * self.sigma


@dataclass(frozen=True)
class WallParams(_Section):
    """Two flat end walls normal to the axis; the one at the top moves at v.

    Each is WCA-like on the z distance with length scale ``sigma`` and sits
    2^(1/6) sigma beyond its end ring, so the undeformed shell feels no force.
    L = (wall separation) - (initial offset) = L0 + v t.
    """

    _name = "walls"
    v: float = _param(-1e-4, doc="velocity of the moving wall (negative compresses)", unit="sigma/tau")
    target: float = _param(0.5, doc="stop when L/L0 reaches this", unit="")
    epsilon: float = _param(1.0, doc="wall energy scale", unit="epsilon")
    sigma: float = _param(0.5, doc="wall length scale (range 2^(1/6) sigma)", unit="sigma")
    update_interval: int = _param(
        10,
        doc="steps between updates of the moving wall's position "
        "(each chunk holds the wall at the chunk's mid-time)",
        kind=int,
    )
    ends: str = _param(
        "free",
        doc="'free' (end rings slide radially on the walls) or 'clamped' "
        "(end rings held at their initial x, y)",
        kind=("free", "clamped"),
    )
    clamp_k: float = _param(
        1e6,
        doc="stiffness of the clamp of the end rings (ends = 'clamped'; as stiff as the lattice, "
        "whose fastest vibration it does not outpace)",
        unit="epsilon/sigma^2",
    )
    friction: float = _param(
        0.0,
        doc="coefficient of Coulomb friction between the shell and each end wall (0: none; "
        "Reference and CPU platforms only)",
    )
    protocol: str | None = _param(
        None,
        doc="how the wall moves (unset: 'steady'): 'steady' (at v), 'quasistatic' (increments, the shell "
        "relaxed after each; docs/protocols.md) or 'adaptive' (dynamics, the speed held or slowed where the "
        "shell softens or an event releases energy)",
        kind=PROTOCOLS,
    )
    force_tolerance: float | None = _param(
        None,
        doc="quasistatic: the largest force on a bead at a relaxed state (unset: 0.01; at least 5e-15 ks a0, "
        "the forces' rounding in double precision); the walls' imbalance is held below it times sqrt(N)",
        unit="epsilon/sigma",
    )
    increment: float | None = _param(
        None, doc="quasistatic: the largest increment of the wall, in L/L0 (unset: 0.001)", unit=""
    )
    min_increment: float | None = _param(
        None,
        doc="quasistatic: the smallest increment, to which a snap is refined, in L/L0 (unset: 1e-6)",
        unit="",
    )
    imperfection: str | None = _param(
        None,
        doc="quasistatic: what breaks the symmetry before each relaxation (unset: 'random'): 'random' (a "
        "seeded Gaussian displacement of rms imperfection_size) or 'thermal' (thermal_steps steps of the "
        "dynamics at its temperature)",
        kind=IMPERFECTIONS,
    )
    imperfection_size: float | None = _param(
        None, doc="quasistatic, random: the rms displacement per bead and axis (unset: 0.001)", unit="sigma"
    )
    thermal_steps: int | None = _param(
        None, doc="quasistatic, thermal: steps of dynamics before each relaxation (unset: 100)", kind=int
    )
    stability_check: bool | None = _param(
        None,
        doc="quasistatic: test each relaxed state for a negative Hessian eigenvalue (LOBPCG) and, where "
        "one is found, leave the saddle along its mode and relax again (unset: false; about 180 force "
        "evaluations an increment)",
        kind=bool,
    )

    def _validate(self):
        self._validate_protocol()
        _check(self.epsilon > 0, "walls.epsilon", f"must be positive, got {self.epsilon}")
        _check(self.friction >= 0, "walls.friction", f"must be >= 0, got {self.friction}")
        _check(
            self.sigma >= TINY, "walls.sigma", f"must be positive (at least {TINY:g} sigma), got {self.sigma}"
        )
        _check(
            self.update_interval >= 1, "walls.update_interval", f"must be >= 1, got {self.update_interval}"
        )
        _check(self.clamp_k > 0, "walls.clamp_k", f"must be positive, got {self.clamp_k}")
        _check(self.target > 0, "walls.target", f"must be positive, got {self.target}")
        if self.v < 0:
            _check(
                self.target < 1,
                "walls.target",
                f"a compression (v < 0) must stop below L/L0 = 1, got {self.target}",
            )
        elif self.v > 0:
            _check(
                self.target > 1,
                "walls.target",
                f"an extension (v > 0) must stop above L/L0 = 1, got {self.target}",
            )

    @property
    def range(self) -> float:
        """Range of each end wall, 2^(1/6) sigma, in sigma."""
        return WCA_RANGE * self.sigma

    def _validate_protocol(self):
        protocol = self.mode
        for key in QUASISTATIC_KEYS:
            if getattr(self, key) is not None:
                _check(
                    protocol == "quasistatic",
                    f"walls.{key}",
                    f"applies to walls.protocol = 'quasistatic' only, not {protocol!r}",
                )
        if protocol != "steady":
            _check(
                self.v != 0, "walls.v", f"a {protocol} compression needs the wall's direction: v < 0 (or > 0)"
            )
        if protocol != "quasistatic":
            return
        q = self.quasistatic
        _check(
            q["force_tolerance"] > 0, "walls.force_tolerance", f"must be positive, got {q['force_tolerance']}"
        )
        _check(0 < q["increment"] < 1, "walls.increment", f"must lie in (0, 1), got {q['increment']}")
        _check(
            0 < q["min_increment"] <= q["increment"],
            "walls.min_increment",
            f"must lie in (0, walls.increment = {q['increment']}], got {q['min_increment']}",
        )
        if q["imperfection"] == "random":
            _check(
                self.thermal_steps is None, "walls.thermal_steps", "applies to imperfection = 'thermal' only"
            )
            _check(
                q["imperfection_size"] >= 0,
                "walls.imperfection_size",
                f"must be >= 0, got {q['imperfection_size']}",
            )
        else:
            _check(
                self.imperfection_size is None,
                "walls.imperfection_size",
                "applies to imperfection = 'random' only",
            )
            _check(q["thermal_steps"] >= 1, "walls.thermal_steps", f"must be >= 1, got {q['thermal_steps']}")

    @property
    def mode(self) -> str:
        """The protocol: walls.protocol, 'steady' where it is unset."""
        return self.protocol or "steady"

    @property
    def quasistatic(self) -> dict:
        """The quasistatic keys with the defaults of the unset ones filled in."""
        return {
            k: QUASISTATIC_DEFAULTS[k] if getattr(self, k) is None else getattr(self, k)
            for k in QUASISTATIC_KEYS
        }


@dataclass(frozen=True)
class ReleaseParams(_Section):
    """A release (``omm-coreshell release SCENE``): compress to L/L0 = ``at``, remove the moving
    wall at once, follow the shell for ``time``.  A plain run ignores this table."""

    _name = "release"
    time: float = _param(doc="how long the shell is followed after the release", unit="tau")
    at: float | None = _param(None, doc="L/L0 at which the moving wall is removed (default: walls.target)")

    def _validate(self):
        if self.at is not None:
            _check(0 < self.at < 1, "release.at", f"must lie in (0, 1), got {self.at}")
        _check(self.time > 0, "release.time", f"must be positive, got {self.time}")


@dataclass(frozen=True)
class DynamicsParams(_Section):
    """Langevin dynamics (LangevinMiddleIntegrator's scheme; compiled on Reference and CPU)."""

    _name = "dynamics"
    temperature: float = _param(0.01, doc="reduced temperature kB T / epsilon")
    friction: float = _param(1.0, doc="Langevin friction", unit="1/tau")
    dt: float = _param(0.0005, doc="time step", unit="tau")
    mass: float = _param(1.0, doc="bead mass", unit="m")
    seed: int = _param(1, doc="random seed of the thermostat (0: a different one every run)", kind=int)

    def _validate(self):
        _check(self.temperature >= 0, "dynamics.temperature", f"must be >= 0, got {self.temperature}")
        _check(self.friction >= 0, "dynamics.friction", f"must be >= 0, got {self.friction}")
        _check(self.dt >= TINY, "dynamics.dt", f"must be positive (at least {TINY:g} tau), got {self.dt}")
        _check(self.mass > 0, "dynamics.mass", f"must be positive, got {self.mass}")
        _check(0 <= self.seed < 2**31, "dynamics.seed", f"must lie in [0, 2^31), got {self.seed}")


@dataclass(frozen=True)
class RunParams(_Section):
    """Where and how to run, and how often to write."""

    _name = "run"
    platform: str = _param("CPU", doc="OpenMM platform by name", kind=PLATFORMS)
    precision: str | None = _param(
        None, doc="'single', 'mixed' or 'double' (CUDA, OpenCL, HIP only)", kind=("single", "mixed", "double")
    )
    threads: int | None = _param(None, doc="CPU threads (CPU platform only; default: all cores)", kind=int)
    forces: str = _param(
        "auto",
        doc="'auto': the compiled shell force and integrator (plugin/) on Reference and CPU where they "
        "are built, OpenMM's Custom forces and LangevinMiddleIntegrator otherwise (GPU platforms); "
        "'plugin': the compiled force (an error where it is not built, and on GPU platforms, where it has "
        "no kernel); 'custom': the Custom forces and "
        "LangevinMiddleIntegrator.  The energies, groups and parameters are the same",
        kind=FORCES,
    )
    steps: int | None = _param(None, doc="number of steps (default: until walls.target)", kind=int)
    report_interval: int = _param(1000, doc="steps between rows of report.csv", kind=int)
    trajectory_interval: int = _param(10000, doc="steps between frames of trajectory.dcd", kind=int)
    checkpoint_interval: int = _param(100000, doc="steps between checkpoints", kind=int)

    def _validate(self):
        for name in ("report_interval", "trajectory_interval", "checkpoint_interval"):
            value = getattr(self, name)
            _check(value >= 1, f"run.{name}", f"must be >= 1, got {value}")
        if self.steps is not None:
            _check(self.steps >= 0, "run.steps", f"must be >= 0, got {self.steps}")
        if self.threads is not None:
            _check(self.threads >= 1, "run.threads", f"must be >= 1, got {self.threads}")
            _check(
                self.platform == "CPU",
                "run.threads",
                f"applies to the CPU platform only, not {self.platform}",
            )
        if self.precision is not None:
            _check(
                self.platform in ("CUDA", "OpenCL", "HIP"),
                "run.precision",
                f"the {self.platform} platform has no precision setting (it is double on Reference, "
                "mixed on CPU); remove the key or choose CUDA, OpenCL or HIP",
            )


SECTIONS = {
    "shell": ShellParams,
    "core": CoreParams,
    "walls": WallParams,
    "dynamics": DynamicsParams,
    "run": RunParams,
    "release": ReleaseParams,
}


@dataclass(frozen=True)
class Scene:
    """One simulation, every parameter validated.

    ``core``, ``walls`` and ``release`` are None when the scene does not have them.

    Parameters
    ----------
    shell : ShellParams
        The [shell] table.
    dynamics : DynamicsParams, default DynamicsParams()
        The [dynamics] table.
    run : RunParams, default RunParams()
        The [run] table.
    core : CoreParams, optional
        The [core] table.
    walls : WallParams, optional
        The [walls] table.
    release : ReleaseParams, optional
        The [release] table; it needs walls with v < 0.

    Raises
    ------
    SceneError
        If the sections do not fit together (a core as wide as the shell or within its wall's range of
        it, a release without a compression, no run.steps with walls that do not move).
    """

    shell: ShellParams
    dynamics: DynamicsParams = field(default_factory=DynamicsParams)
    run: RunParams = field(default_factory=RunParams)
    core: CoreParams | None = None
    walls: WallParams | None = None
    release: ReleaseParams | None = None

    def __post_init__(self):
        s = self.shell
        if self.release is not None:
            _check(
                self.walls is not None and self.walls.v < 0,
                "release",
                "a release needs a compression: [walls] with v < 0",
            )
        if self.core is not None:
            gap = s.R0 - self.core.R_in
            _check(gap > 0, "core.R_in", f"must be smaller than shell.R0 = {s.R0}, got {self.core.R_in}")
            _check(
                gap > self.core.range,
                "core.R_in",
                f"the shell starts in contact with the core: the gap R0 - R_in = {gap:.3g} must exceed "
                f"the core wall's range 2^(1/6) core.sigma = {self.core.range:.3g}",
            )
        for key, mu in (("core.friction", self.core_friction), ("walls.friction", self.wall_friction)):
            _check(
                mu == 0 or self.run.platform in FRICTION_PLATFORMS,
                key,
                f"Coulomb friction is computed by the compiled ShellIntegrator, on the "
                f"{' and '.join(FRICTION_PLATFORMS)} platforms only, not {self.run.platform}; set it to 0 "
                "or run on CPU",
            )
        w = self.walls
        if w is not None and w.mode != "steady":
            _check(
                self.release is None, "release", f"a release follows a steady compression, not a {w.mode} one"
            )
        if w is not None and w.mode == "adaptive":
            _check(
                self.run.report_interval % w.update_interval == 0,
                "run.report_interval",
                f"the adaptive wall decides at every row: it must be a multiple of walls.update_interval "
                f"({w.update_interval}), got {self.run.report_interval}",
            )
        if w is not None and w.mode == "quasistatic":
            floor = FORCE_RESOLUTION * s.ks * s.a0
            _check(
                w.quasistatic["force_tolerance"] >= floor,
                "walls.force_tolerance",
                f"below what the forces resolve in double precision, {FORCE_RESOLUTION:g} ks a0 = "
                f"{floor:.2g} here: no relaxation would reach it (a 152-bead shell at ks = 2e5 reaches "
                f"1e-9 in 1e5 force evaluations and never 1e-10); got {w.quasistatic['force_tolerance']:g}",
            )
            _check(
                s.plasticity != "permanent_set",
                "walls.protocol",
                "a permanent_set shell's rest angles follow its dynamics; use 'steady' or 'adaptive' with it",
            )
            _check(
                not (self.has_friction and w.quasistatic["imperfection"] == "thermal"),
                "walls.imperfection",
                "with friction a quasistatic increment's friction is that of the relaxation "
                "(run/static_friction.py), and thermal seeding would add the dynamics' friction to it; "
                "use imperfection = 'random'",
            )
            _check(
                not w.quasistatic["stability_check"]
                or self.run.platform in ("Reference", "CPU")
                or self.run.precision == "double",
                "walls.stability_check",
                f"its Hessian-vector products are differences of forces 1e-4 sigma apart, which single "
                f"and mixed precision cannot resolve (measured on OpenCL: Ritz values 40% to 90% off); "
                f"set run.precision = 'double' on {self.run.platform}, or run on CPU",
            )
        if self.run.steps is None:
            if w is None or w.v == 0:
                raise SceneError(
                    "run.steps: a scene whose walls do not move (no [walls], or walls.v = 0) "
                    "must say how many steps to run"
                )
            _check(self.n_steps >= 1, "walls.target", f"L/L0 = {w.target} is reached in less than one step")

    @property
    def core_friction(self) -> float:
        """core.friction, 0 without a core."""
        return 0.0 if self.core is None else self.core.friction

    @property
    def wall_friction(self) -> float:
        """walls.friction, 0 without walls."""
        return 0.0 if self.walls is None else self.walls.friction

    @property
    def has_friction(self) -> bool:
        """Whether the scene has Coulomb friction with the core or the walls."""
        return self.core_friction > 0 or self.wall_friction > 0

    @property
    def gap(self) -> float | None:
        """R0 - R_in in sigma, or None without a core."""
        return None if self.core is None else self.shell.R0 - self.core.R_in

    @property
    def n_steps(self) -> int:
        """Steps to run: run.steps if given, else until L/L0 = walls.target."""
        if self.run.steps is not None:
            return self.run.steps
        travel = (self.walls.target - 1.0) * self.shell.length
        return int(math.ceil(travel / (self.walls.v * self.dynamics.dt) - 1e-9))

    def L_over_L0(self, time: float) -> float:
        """L/L0 at ``time`` (tau) of a compression from t = 0: L = L0 + v t (1 without walls).

        L0 here is the built length (``shell.length``).

        Parameters
        ----------
        time : float
            Time since the start of the compression, in tau.

        Returns
        -------
        float
            L/L0.
        """
        v = 0.0 if self.walls is None else self.walls.v
        return 1.0 + v * time / self.shell.length

    def derived(self) -> dict[str, Any]:
        """Quantities that follow from the parameters, as written in [derived].

        Returns
        -------
        dict
            kb (epsilon/rad^2), t (sigma), n_per_ring, n_rings, n_beads, length (sigma), ring_spacing
            (sigma), n_steps and temperature_kelvin (the reduced temperature in kelvin, T*/KB with KB
            in kJ/(mol K)).
        """
        s = self.shell
        return {
            "kb": s.bending_stiffness,
            "t": s.thickness,
            "n_per_ring": s.n_per_ring,
            "n_rings": s.n_rings,
            "n_beads": s.n_beads,
            "length": s.length,
            "ring_spacing": s.ring_spacing,
            "n_steps": self.n_steps,
            "temperature_kelvin": self.dynamics.temperature / 0.00831446261815324,
        }


#: The derived key of a change: ``core.R_in = shell.R0 - gap``, set after every other change.
GAP = "gap"


def apply_changes(tables: Mapping[str, Any], changes: Mapping[str, Any]) -> dict:
    """Scene tables with ``changes`` applied: the one way the package changes a scene by keys.

    The changes are applied in order:

    - ``"<table>.<key>": value`` sets the key; ``None`` removes it (its default then applies);
    - ``"<table>": mapping`` merges the mapping over the table (its keys replace those there);
      ``"<table>": None`` removes the table;
    - setting ``shell.t`` removes ``shell.kb`` and the other way round (a table that gives both
      keeps both, which :func:`scene_from_dict` refuses);
    - ``"gap"`` sets ``core.R_in = shell.R0 - gap``, after all the others (so ``shell.R0`` and
      the gap may change together).

    Parameters
    ----------
    tables : Mapping
        Scene tables (table name -> {key: value}), as :func:`scene_to_dict` or a TOML file gives
        them; not modified.
    changes : Mapping
        Dotted key, table name or ``gap`` -> value.

    Returns
    -------
    dict
        A deep copy of ``tables`` with the changes applied, not validated.

    Raises
    ------
    SceneError
        If ``gap`` is not a number, or ``shell.R0`` is not numeric when ``gap`` is given.
    """
    d = copy.deepcopy(dict(tables))
    for key, value in changes.items():
        if key == GAP:
            continue
        if "." not in key:
            if value is None:
                d.pop(key, None)
                continue
            table = dict(value)
            d.setdefault(key, {}).update(copy.deepcopy(table))
            if key == "shell":  # t and kb exclude each other: the one the table gives wins
                for name, other in (("t", "kb"), ("kb", "t")):
                    if name in table and other not in table:
                        d["shell"].pop(other, None)
            continue
        section, name = key.split(".", 1)
        d.setdefault(section, {})
        if value is None:
            d[section].pop(name, None)
            continue
        d[section][name] = value
        if section == "shell" and name in ("t", "kb"):
            d["shell"].pop("kb" if name == "t" else "t", None)
    if GAP in changes:
        gap = changes[GAP]
        r0 = d.get("shell", {}).get("R0")
        if isinstance(gap, bool) or not isinstance(gap, (int, float)):
            raise SceneError(f"gap: expected a number, got {gap!r}")
        if isinstance(r0, bool) or not isinstance(r0, (int, float)):
            raise SceneError("gap: needs a numeric shell.R0 to set core.R_in = shell.R0 - gap")
        d.setdefault("core", {})["R_in"] = float(r0) - float(gap)
    return d


def replace(scene: Scene, **changes: Any) -> Scene:
    """A copy of ``scene`` with keys changed: ``replace(s, **{"core.R_in": 8.0})``.

    The changes are those of :func:`apply_changes`: a dotted key set to None removes the key (its
    default then applies), ``"core": None`` removes a table, a table name with a mapping merges it
    over the table, ``gap`` sets ``core.R_in = shell.R0 - gap``; setting ``shell.t`` removes
    ``shell.kb`` and the other way round.

    Parameters
    ----------
    scene : Scene
        The scene.
    **changes
        Dotted key -> value, table name -> mapping or None, or ``gap`` -> sigma.

    Returns
    -------
    Scene
        The changed scene, validated again.

    Raises
    ------
    SceneError
        If the changed scene is invalid.
    """
    return scene_from_dict(apply_changes(scene_to_dict(scene), changes))


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """Validate a mapping of tables into a Scene.

    A ``[derived]`` table, when present, is checked against the parameters.

    Parameters
    ----------
    data : Mapping
        Table name -> {key: value}, as a TOML scene file gives it.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    SceneError
        Naming the bad key: an unknown table or key, a missing required key, a bad value, or a
        ``[derived]`` value that does not match.
    """
    if not isinstance(data, Mapping):
        raise SceneError(f"a scene is a table of tables, got {type(data).__name__}")
    unknown = set(data) - set(SECTIONS) - {"derived"}
    if "sweep" in unknown and unknown <= SWEEP_TABLES:
        raise SceneError(
            "a sweep file (tables sweep, base, axes), not a scene: run it with "
            "omm-coreshell sweep FILE --out DIR"
        )
    if unknown:
        raise SceneError(
            f"unknown table(s) {', '.join(sorted(map(repr, unknown)))}; known: {', '.join(list(SECTIONS))}"
        )
    if "shell" not in data:
        raise SceneError("shell: the [shell] table is required")
    parts = {}
    for name, cls in SECTIONS.items():
        if name not in data:
            continue
        table = data[name]
        if not isinstance(table, Mapping):
            raise SceneError(f"{name}: expected a table, got {table!r}")
        known = {f.name for f in fields(cls)}
        bad = set(table) - known
        if bad:
            raise SceneError(
                f"{name}.{sorted(bad)[0]}: unknown key; the [{name}] keys are {', '.join(sorted(known))}"
            )
        try:
            parts[name] = cls(**table)
        except TypeError as exc:  # a required key is missing
            missing = [
                f.name for f in fields(cls) if f.default is dataclasses.MISSING and f.name not in table
            ]
            raise SceneError(f"{name}.{missing[0]}: required key is missing") from exc
    scene = Scene(**parts)
    if "derived" in data:
        _check_derived(scene, data["derived"])
    return scene


def _check_derived(scene: Scene, derived: Mapping[str, Any]) -> None:
    expected = scene.derived()
    for key, value in derived.items():
        if key not in expected:
            raise SceneError(f"derived.{key}: unknown derived quantity")
        if not math.isclose(float(value), float(expected[key]), rel_tol=1e-9, abs_tol=1e-12):
            raise SceneError(
                f"derived.{key}: the file says {value} but the parameters give {expected[key]}; "
                "the [derived] table is written by runs and must not be edited"
            )


def scene_to_dict(scene: Scene, *, resolved: bool = False) -> dict[str, dict[str, Any]]:
    """The scene as plain tables.  With ``resolved``, add the [derived] table.

    Parameters
    ----------
    scene : Scene
        The scene.
    resolved : bool, default False
        Add the [derived] table (:meth:`Scene.derived`).

    Returns
    -------
    dict
        Table name -> {key: value}; absent sections and keys whose value is None are left out.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in SECTIONS:
        part = getattr(scene, name)
        if part is None:
            continue
        out[name] = {f.name: getattr(part, f.name) for f in fields(part) if getattr(part, f.name) is not None}
    if resolved:
        out["derived"] = scene.derived()
    return out
