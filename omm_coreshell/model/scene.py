"""Scenes: the validated, frozen parameters of one simulation, read from TOML.

A scene file has the tables ``[shell]``, ``[core]``, ``[walls]``,
``[dynamics]`` and ``[run]`` (see README.md for every key).  ``[core]`` and
``[walls]`` are optional: a scene without them gets no force for them.
Everything is in reduced Lennard-Jones units (sigma, epsilon, m, tau).

``load_scene(path)`` reads a file, ``scene_from_dict(d)`` a mapping, and
``dump_scene(scene)`` writes the resolved scene back (every default filled in,
derived quantities such as ``kb`` in a ``[derived]`` table), which
``load_scene`` reads back to an equal scene.

Bad input fails at once with a :class:`SceneError` that names the key
(``shell.t``) and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: The one TOML reader of the package (tomllib, or tomli before Python 3.11).
parse_toml = tomllib.loads
TOMLDecodeError = tomllib.TOMLDecodeError

__all__ = [
    "SceneError",
    "ShellParams",
    "CoreParams",
    "WallParams",
    "DynamicsParams",
    "RunParams",
    "Scene",
    "load_scene",
    "scene_from_dict",
    "dump_scene",
    "replace",
]

#: WCA cutoff in units of its sigma: 2**(1/6).
WCA_RANGE = 2.0 ** (1.0 / 6.0)
#: Platforms OpenMM may offer, by name.
PLATFORMS = ("Reference", "CPU", "CUDA", "OpenCL", "HIP")
#: run.forces: how the stretching, bending, core and wall terms are computed.
FORCES = ("auto", "plugin", "custom")
#: The smallest number of rings a shell may have.
MIN_RINGS = 4


class SceneError(ValueError):
    """A scene has an unknown key, a value of the wrong type, or an impossible value."""


def _param(default=dataclasses.MISSING, *, doc: str, unit: str = "", kind: type | tuple = float):
    return field(default=default, metadata={"doc": doc, "unit": unit, "kind": kind})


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
        _check(self.a0 > 0, "shell.a0", f"must be positive, got {self.a0}")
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
        _check(self.wca_sigma > 0, "shell.wca_sigma", f"must be positive, got {self.wca_sigma}")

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
    """A rigid, frictionless coaxial cylinder of radius R_in inside the shell.

    The wall is WCA-like on d = r - R_in, with length scale ``sigma``: it
    acts only for d < 2^(1/6) sigma, so an undeformed shell whose gap
    R0 - R_in exceeds that range feels no force.
    """

    _name = "core"
    R_in: float = _param(doc="core radius", unit="sigma")
    epsilon: float = _param(1.0, doc="core wall energy scale", unit="epsilon")
    sigma: float = _param(0.5, doc="core wall length scale (range 2^(1/6) sigma)", unit="sigma")

    def _validate(self):
        _check(self.R_in > 0, "core.R_in", f"must be positive, got {self.R_in}")
        _check(self.epsilon > 0, "core.epsilon", f"must be positive, got {self.epsilon}")
        _check(self.sigma > 0, "core.sigma", f"must be positive, got {self.sigma}")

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

    def _validate(self):
        _check(self.epsilon > 0, "walls.epsilon", f"must be positive, got {self.epsilon}")
        _check(self.sigma > 0, "walls.sigma", f"must be positive, got {self.sigma}")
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
        _check(self.dt > 0, "dynamics.dt", f"must be positive, got {self.dt}")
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
        "'plugin': the compiled force (an error if it is not built); 'custom': the Custom forces and "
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
        if self.run.steps is None:
            w = self.walls
            if w is None or w.v == 0:
                raise SceneError(
                    "run.steps: a scene whose walls do not move (no [walls], or walls.v = 0) "
                    "must say how many steps to run"
                )
            _check(self.n_steps >= 1, "walls.target", f"L/L0 = {w.target} is reached in less than one step")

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


def replace(scene: Scene, **changes: Any) -> Scene:
    """A copy of ``scene`` with dotted keys changed: ``replace(s, **{"core.R_in": 8.0})``.

    ``"core": None`` removes a section; a dotted key set to None removes the key (its default then
    applies); setting ``shell.t`` removes ``shell.kb`` and the other way round.

    Parameters
    ----------
    scene : Scene
        The scene.
    **changes
        Dotted key -> value, or section name -> table (a mapping) or None.

    Returns
    -------
    Scene
        The changed scene, validated again.

    Raises
    ------
    SceneError
        If the changed scene is invalid.
    """
    d = scene_to_dict(scene)
    for key, value in changes.items():
        if "." not in key:
            if value is None:
                d.pop(key, None)
            else:
                d[key] = dict(value)
            continue
        section, name = key.split(".", 1)
        d.setdefault(section, {})
        if value is None:
            d[section].pop(name, None)
        else:
            d[section][name] = value
        if section == "shell" and name in ("t", "kb") and value is not None:
            d["shell"].pop("kb" if name == "t" else "t", None)
    return scene_from_dict(d)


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


def read_toml(path: str | Path) -> dict:
    """The tables of a TOML scene file, unvalidated.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    dict
        The parsed tables.

    Raises
    ------
    SceneError
        Naming the file, if it is absent, a folder, unreadable, not UTF-8 or not TOML.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a folder, not a scene file") from None
    except OSError as exc:  # no permission, an I/O error
        raise SceneError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise SceneError(
            f"{path}: is not UTF-8 text ({exc.reason} at byte {exc.start}); a scene file is TOML, UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None


def load_scene(path: str | Path) -> Scene:
    """Read a TOML scene file into a validated Scene.

    Parameters
    ----------
    path : str or Path
        The TOML scene file.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    SceneError
        If the file is absent, not TOML, or not a valid scene (the message starts with the path).
    """
    data = read_toml(path)
    try:
        return scene_from_dict(data)
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None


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


def toml_value(value: Any) -> str:
    """One value as TOML text.

    Parameters
    ----------
    value : bool, int, float or str
        The value.

    Returns
    -------
    str
        ``true``/``false``, the integer, ``repr`` of the float, or the string quoted and escaped.

    Raises
    ------
    TypeError
        For any other type.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {value!r} to TOML")


def dump_scene(scene: Scene) -> str:
    """The resolved scene as TOML text: every key, every default, and [derived].

    Each key is followed by a comment giving its meaning and unit.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    str
        The TOML text; :func:`load_scene` reads it back to an equal scene.
    """
    lines = [
        "# Resolved by omm_coreshell: every default filled in. Reduced LJ units.",
        "# [derived] is computed from the rest and checked when read back.",
        "",
    ]
    for name, table in scene_to_dict(scene, resolved=True).items():
        cls = SECTIONS.get(name)
        lines.append(f"[{name}]")
        docs = {f.name: f.metadata for f in fields(cls)} if cls else {}
        for key, value in table.items():
            meta = docs.get(key, {})
            comment = (
                f"  # {meta['doc']}" + (f" [{meta['unit']}]" if meta.get("unit") else "") if meta else ""
            )
            lines.append(f"{key} = {toml_value(value)}{comment}")
        lines.append("")
    return "\n".join(lines)


def reference_markdown() -> str:
    """Every scene key with its default, unit and meaning, as Markdown (docs/scenes.md).

    Returns
    -------
    str
        The Markdown text: per table, the first line of its class docstring and a table of its keys.
    """
    out = [
        "# Scene keys",
        "",
        "Generated from `omm_coreshell/model/scene.py` by "
        "`python -m omm_coreshell.model.scene > docs/scenes.md`;",
        "a test checks that it matches the code. Reduced Lennard-Jones units throughout.",
        "`[core]` and `[walls]` are optional: a scene without them has no force for them.",
    ]
    for name, cls in SECTIONS.items():
        out += [
            "",
            f"## [{name}]",
            "",
            (cls.__doc__ or "").strip().splitlines()[0],
            "",
            "| key | default | unit | meaning |",
            "|---|---|---|---|",
        ]
        for f in fields(cls):
            default = (
                "required"
                if f.default is dataclasses.MISSING
                else ("none" if f.default is None else toml_value(f.default))
            )
            doc = f.metadata["doc"].replace("|", "\\|")
            out.append(f"| `{f.name}` | {default} | {f.metadata.get('unit', '')} | {doc} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(reference_markdown(), end="")
