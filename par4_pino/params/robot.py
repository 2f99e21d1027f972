"""Frozen, validated robot parameters loaded from one TOML file.

Units: SI (m, kg, kg m², m/s²); angles are stored in radians (the file gives degrees in
keys ending ``_deg``). Limb order is 1..4 everywhere; arrays over limbs are ``(4, ...)``.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._io import check_path_type, parse_text_input
from ..errors import InvalidInputError, ParameterError

DEFAULT_ROBOT_FILE = Path(__file__).with_name("default_robot.toml")
#: The home pose χ = (x, y, z, φ) [m, m, m, rad]: the centre of the paper's pick-and-place
#: cycle (which runs ±0.1525 m along x about it) and the pose of ``par4 info``'s check value.
#: :func:`load_robot` refuses a robot that cannot reach it in the working assembly mode.
HOME_POSE = (0.0, 0.0, -0.45, 0.0)
#: Largest magnitude of any number in a parameter file (SI units, degrees): far beyond any
#: robot, and small enough that the model's squares and products cannot overflow float64.
MAX_MAGNITUDE = 1e6
#: Smallest value of a parameter that must be positive (a length, a mass, the screw lead).
MIN_POSITIVE = 1e-9
#: Smallest height of the upper sub-platform's centre above the lower's, as a fraction of the
#: nominal Δz0, in the working assembly mode (the sub-platforms neither touch nor cross).
MIN_GAP_FRACTION = 0.01
#: Limbs of the robot, one actuated joint each (the file gives one entry per limb).
N_LIMBS = 4
#: Degrees of freedom of the platform, the pose χ = (x, y, z, φ) (Schönflies motion).
POSE_DOF = 4
PLATFORMS = ("upper", "lower")


@dataclass(frozen=True)
class BaseParameters:
    """The fixed base.

    Attributes:
        joint_centres: centres A_i of the actuated joints [m], shape (4, 3).
        alpha: rotation about z of the actuated axis frames R_i = Rz(α_i) Ry(β_i) [rad], (4,).
        beta: rotation about y of the actuated axis frames [rad], (4,).
    """

    joint_centres: tuple[tuple[float, float, float], ...]
    alpha: tuple[float, ...]
    beta: tuple[float, ...]


@dataclass(frozen=True)
class ArmParameters:
    """Inner arms and parallelogram outer arms.

    Attributes:
        inner_length: b, from A_i to the elbow B_i [m].
        inner_mass: m_b, mass of one inner arm [kg] (Table I).
        inner_radius: radius of the inner arm's cross-section [m] (complete model only).
        rod_length: l, length of a parallelogram rod, B_i to C_i [m].
        rod_mass: m_l, mass of one rod [kg] (Table I); a parallelogram has two.
        rod_spacing: w, distance between a parallelogram's two rods along u_i [m].
        rod_radius: radius of a rod's cross-section [m] (complete model only).
    """

    inner_length: float
    inner_mass: float
    inner_radius: float
    rod_length: float
    rod_mass: float
    rod_spacing: float
    rod_radius: float


@dataclass(frozen=True)
class PlatformParameters:
    """The two sub-platforms, the helical pair and the end-effector shaft.

    Attributes:
        attachment_radius: r in c_i = r (cos γ_i, sin γ_i, 0) [m].
        attachment_angle: γ_i [rad], (4,).
        limb_platform: ``"upper"`` or ``"lower"`` for each limb.
        screw_lead: h, rise of the helical pair per revolution [m].
        height_offset: Δz0, height of the upper sub-platform's centre above the lower's
            at φ = 0 [m].
        upper_mass: m_up [kg] (Table I).
        lower_mass: m_low [kg] (Table I), shaft included.
        disc_radius: radius of each sub-platform modelled as a thin disc [m] (complete model).
        shaft_mass: part of ``lower_mass`` that rotates with the end-effector [kg].
        shaft_inertia: the end-effector's I_zz: of everything that turns with φ (shaft and
            tool, no payload) about the φ axis [kg m²]. The default 5·10⁻⁶ is the bare
            50 g shaft; the helix multiplies it by (2π/h)² into an apparent mass on the
            sub-platforms' relative motion (see ``docs/parameters.md``).
        shaft_length: length of the shaft below the lower sub-platform [m].
    """

    attachment_radius: float
    attachment_angle: tuple[float, ...]
    limb_platform: tuple[str, ...]
    screw_lead: float
    height_offset: float
    upper_mass: float
    lower_mass: float
    disc_radius: float
    shaft_mass: float
    shaft_inertia: float
    shaft_length: float


#: Defaults of the ``[actuators]`` section (assumptions, see ``docs/parameters.md``): the
#: paper's saturation torque (Fig. 12), a continuous torque of about a third of it, a joint
#: speed limit well above the paper's cycle, direct drive and no rotor inertia.
ACTUATOR_DEFAULTS: dict[str, float | None] = {
    "peak_torque": 100.0,
    "continuous_torque": 35.0,
    "max_speed": 30.0,
    "knee_speed": None,
    "gear_ratio": 1.0,
    "rotor_inertia": 0.0,
}


def _per_joint(name: str, value: Any, *, positive: bool, n: int = N_LIMBS) -> tuple[float, ...]:
    """One number for all joints or ``n`` numbers (one per joint), checked: finite, within
    :data:`MAX_MAGNITUDE`, positive (``positive``) or not negative."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        if len(value) != n:
            raise ParameterError(
                name, f"expected one number or {n} (one per joint), got {len(value)}"
            )
        items = [(v, f" (joint {k + 1})") for k, v in enumerate(value)]
    else:
        items = [(value, "")] * n
    out = []
    for v, where in items:
        f = _check_value(name, "pos" if positive else "nonneg", v, None, where)
        out.append(f)
    return tuple(out)


@dataclass(frozen=True)
class ActuatorParameters:
    """The joint actuators, at the joint (after the gear): section ``[actuators]``.

    Each field is one value per joint (the file may give one number for all). Constructed
    values are validated and normalised to tuples of floats.

    Attributes:
        peak_torque: |τ| the drive can give [N m], (n,); the paper's 100 N m (Fig. 12).
        continuous_torque: RMS torque sustainable without overheating [N m], (n,).
        max_speed: largest joint speed [rad/s], (n,); no torque beyond it.
        knee_speed: speed [rad/s] up to which the peak torque is available, (n,), or None
            (flat peak up to ``max_speed``); beyond it the limit falls linearly to 0 at
            ``max_speed``.
        gear_ratio: N, motor turns per joint turn, (n,).
        rotor_inertia: J_r, motor-side rotor inertia [kg m²], (n,); N² J_r adds to each
            actuated joint's inertia in every model and plant.

    Raises:
        ParameterError: naming ``actuators.<field>`` and the reason (not a number, not
            finite, not positive, negative inertia, wrong count, knee ≥ max speed,
            continuous above peak).
    """

    peak_torque: tuple[float, ...] = (100.0,) * N_LIMBS
    continuous_torque: tuple[float, ...] = (35.0,) * N_LIMBS
    max_speed: tuple[float, ...] = (30.0,) * N_LIMBS
    knee_speed: tuple[float, ...] | None = None
    gear_ratio: tuple[float, ...] = (1.0,) * N_LIMBS
    rotor_inertia: tuple[float, ...] = (0.0,) * N_LIMBS

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name == "knee_speed":
                continue
            norm = _per_joint(f"actuators.{f.name}", v, positive=f.name != "rotor_inertia")
            object.__setattr__(self, f.name, norm)
        for k in range(N_LIMBS):
            if self.continuous_torque[k] > self.peak_torque[k]:
                raise ParameterError(
                    "actuators.continuous_torque",
                    f"joint {k + 1}: must not exceed actuators.peak_torque "
                    f"({self.peak_torque[k]:g} N m), got {self.continuous_torque[k]:g} N m",
                )
            if self.knee_speed is not None and not self.knee_speed[k] < self.max_speed[k]:
                raise ParameterError(
                    "actuators.knee_speed",
                    f"joint {k + 1}: must be less than actuators.max_speed "
                    f"({self.max_speed[k]:g} rad/s), got {self.knee_speed[k]:g} rad/s",
                )

    @property
    def reflected_inertia(self) -> np.ndarray:
        """N² J_r, the rotor inertia seen at each joint [kg m²], (n,)."""
        return np.asarray(self.gear_ratio) ** 2 * np.asarray(self.rotor_inertia)

    def torque_limit(self, dtheta: Any) -> np.ndarray:
        """The envelope: largest |τ| [N m] available at joint speeds θ̇ [rad/s], (..., n).

        Symmetric in |θ̇|: the peak torque up to the knee (or up to ``max_speed`` without a
        knee), then falling linearly to 0 at ``max_speed``; 0 beyond ``max_speed``.
        """
        w = np.abs(np.asarray(dtheta, dtype=float))
        if w.shape[-1:] != (N_LIMBS,):
            raise InvalidInputError(f"dtheta must have shape (..., {N_LIMBS}), got {w.shape}")
        peak, top = np.asarray(self.peak_torque), np.asarray(self.max_speed)
        if self.knee_speed is None:
            lim = np.where(w <= top, peak, 0.0)
        else:
            knee = np.asarray(self.knee_speed)
            falling = peak * (top - w) / (top - knee)
            lim = np.where(w <= knee, peak, np.clip(falling, 0.0, None))
        return np.where(np.isnan(w), np.nan, lim)


@dataclass(frozen=True)
class PayloadParameters:
    """What the end-effector carries: section ``[payload]``.

    The payload is rigid on the shaft axis (at the tool tip, ``platform.shaft_length``
    below the lower sub-platform) and turns with φ.

    Attributes:
        mass: [kg], ≥ 0.
        inertia_zz: its I_zz about the end-effector (φ) axis [kg m²], ≥ 0.

    Raises:
        ParameterError: naming ``payload.mass`` or ``payload.inertia_zz`` (not a number,
            not finite, negative).
    """

    mass: float = 0.0
    inertia_zz: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _check_value(f"payload.{f.name}", "nonneg", getattr(self, f.name), None)
            object.__setattr__(self, f.name, v)

    @property
    def is_zero(self) -> bool:
        """True if the payload has neither mass nor inertia."""
        return self.mass == 0.0 and self.inertia_zz == 0.0


@dataclass(frozen=True)
class InterferenceParameters:
    """The mechanism's interference limits (the robot file's ``[interference]``): assumptions,
    no source gives them (see ``docs/parameters.md``). They change no model, only which poses
    are refused (:mod:`par4_pino.kinematics.modes`).

    Attributes:
        min_gap: g_min, the smallest height of the upper sub-platform's centre above the
            lower's [m]: below it the sub-platforms touch or pass through each other
            (default Δz0/100).
        screw_travel: g_max, the largest height of the upper sub-platform's centre above the
            lower's that the screw's thread allows [m] (default l, one rod length).
    """

    min_gap: float
    screw_travel: float


@dataclass(frozen=True)
class RobotParameters:
    """Everything that describes one robot. Build with :func:`load_robot`.

    Attributes:
        name: a label.
        base, arms, platform: the parts, see their classes.
        gravity: g [m/s²], acting along −z.
        source: the file it was read from (not part of the robot's identity).
        actuators: the joint drives (limits, gear, rotor), :class:`ActuatorParameters`.
        payload: what the end-effector carries, :class:`PayloadParameters`.
        interference: the interference limits (:class:`InterferenceParameters`); None: the
            defaults g_min = Δz0/100 and g_max = l (:attr:`gap_limits`).
    """

    name: str
    base: BaseParameters
    arms: ArmParameters
    platform: PlatformParameters
    gravity: float
    source: str | None = field(default=None, compare=False)
    actuators: ActuatorParameters = field(default_factory=ActuatorParameters)
    payload: PayloadParameters = field(default_factory=PayloadParameters)
    interference: InterferenceParameters | None = None

    # ----- derived geometry (numpy, read-only views recomputed on demand) -----
    @property
    def n_limbs(self) -> int:
        """Number of limbs = actuated joints, the length of θ."""
        return len(self.base.joint_centres)

    @property
    def a(self) -> np.ndarray:
        """A_i, actuated joint centres [m], (4, 3)."""
        return np.array(self.base.joint_centres, dtype=float)

    @property
    def R(self) -> np.ndarray:
        """R_i = Rz(α_i) Ry(β_i), actuated axis frames, (4, 3, 3)."""
        return np.array([_rz(al) @ _ry(be) for al, be in zip(self.base.alpha, self.base.beta)])

    @property
    def u(self) -> np.ndarray:
        """u_i = R_i e_z, unit actuated axes, (4, 3)."""
        return self.R[:, :, 2].copy()

    @property
    def c(self) -> np.ndarray:
        """c_i, attachment points relative to their sub-platform's centre [m], (4, 3)."""
        r = self.platform.attachment_radius
        g = np.array(self.platform.attachment_angle)
        return np.stack([r * np.cos(g), r * np.sin(g), np.zeros_like(g)], axis=1)

    @property
    def platform_groups(self) -> tuple[int, ...]:
        """The sub-platform of each limb as an index, 0 upper and 1 lower: which joints share
        a fuzzy controller (§IV-B: joints 1, 3 and joints 2, 4 on the default robot)."""
        return tuple(0 if p == "upper" else 1 for p in self.platform.limb_platform)

    @property
    def on_upper(self) -> np.ndarray:
        """σ_i = 1.0 if limb i is on the upper sub-platform, else 0.0, (4,)."""
        return np.array([1.0 if p == "upper" else 0.0 for p in self.platform.limb_platform])

    @property
    def pitch(self) -> float:
        """h / 2π [m/rad]: rise of the upper sub-platform per radian of φ."""
        return self.platform.screw_lead / (2.0 * math.pi)

    @property
    def gap_limits(self) -> tuple[float, float]:
        """(g_min, g_max) [m], the interference limits: the robot keeps the upper
        sub-platform's centre g = Δz0 + pφ above the lower's with g_min < g < g_max
        (``interference.min_gap``, ``interference.screw_travel``; without them g_min =
        Δz0/100, they neither touch nor cross, and g_max = l, one rod length: no source gives
        either)."""
        if self.interference is not None:
            return self.interference.min_gap, self.interference.screw_travel
        return MIN_GAP_FRACTION * self.platform.height_offset, self.arms.rod_length

    @property
    def phi_limits(self) -> tuple[float, float]:
        """(φ_min, φ_max) [rad]: the range of φ of :attr:`gap_limits`, (g − Δz0)/p."""
        dz0, p = self.platform.height_offset, self.pitch
        g_min, g_max = self.gap_limits
        return (g_min - dz0) / p, (g_max - dz0) / p

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain data (angles in radians), for saving beside results."""
        d = asdict(self)
        d.pop("source")
        return d

    def fingerprint(self) -> str:
        """A short hash of the robot's mechanics (used in cache keys of compiled models).

        ``actuators`` and ``payload`` enter only when they differ from their defaults, so a
        robot that does not use them keeps the fingerprint (and the compiled caches) it had
        before the sections existed. The interference limits change no model, so they are
        not part of it: results record them beside it (:meth:`to_dict`).
        """
        d = self.to_dict()
        d.pop("interference")
        for key, default in (("actuators", ActuatorParameters()), ("payload", PayloadParameters())):
            if getattr(self, key) == default:
                d.pop(key)
        blob = json.dumps(d, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def with_payload(self, mass: float, inertia_zz: float = 0.0) -> RobotParameters:
        """The same robot carrying a payload of ``mass`` [kg] and ``inertia_zz`` [kg m²].

        Raises:
            ParameterError: a negative, NaN or infinite value (naming ``payload.mass`` or
                ``payload.inertia_zz``).
        """
        return replace(self, payload=PayloadParameters(mass=mass, inertia_zz=inertia_zz))


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# --------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------

# key -> kind: "pos" (> 0), "nonneg" (>= 0), "real" (finite), "limbs" (4 finite),
# "points" (4 x 3 finite), "platforms" (4 of upper/lower), "str"
_SCHEMA: dict[str, dict[str, str]] = {
    "": {"name": "str"},
    "base": {"joint_centres": "points", "alpha_deg": "limbs", "beta_deg": "limbs"},
    "arms": {
        "inner_length": "pos",
        "inner_mass": "pos",
        "inner_radius": "nonneg",
        "rod_length": "pos",
        "rod_mass": "pos",
        "rod_spacing": "nonneg",
        "rod_radius": "nonneg",
    },
    "platform": {
        "attachment_radius": "nonneg",
        "attachment_angle_deg": "limbs",
        "limb_platform": "platforms",
        "screw_lead": "pos",
        "height_offset": "real",
        "upper_mass": "pos",
        "lower_mass": "pos",
        "disc_radius": "nonneg",
        "shaft_mass": "nonneg",
        "shaft_inertia": "nonneg",
        "shaft_length": "nonneg",
    },
    "environment": {"gravity": "nonneg"},
}
#: Optional sections: key → kind, as :data:`_SCHEMA` (absent: the defaults of their class).
_OPTIONAL: dict[str, dict[str, str]] = {
    "interference": {"min_gap": "pos", "screw_travel": "pos"},
}


#: Sections a file may leave out: name -> their keys (the defaults are the classes').
_OPTIONAL_SECTIONS: dict[str, tuple[str, ...]] = {
    "actuators": tuple(ACTUATOR_DEFAULTS),
    "payload": ("mass", "inertia_zz"),
}


def _optional_section(data: dict[str, Any], section: str, cls: type, source: str | None) -> Any:
    """The dataclass ``cls`` of the optional ``section`` (its defaults where absent)."""
    table = data.get(section, {})
    if not isinstance(table, dict):
        raise ParameterError(section, "expected a table", source)
    for key in table:
        if key not in _OPTIONAL_SECTIONS[section]:
            raise ParameterError(f"{section}.{key}", "unknown field", source)
    try:
        return cls(**table)
    except ParameterError as exc:
        raise ParameterError(exc.field, exc.reason, source) from None


def _check_value(name: str, kind: str, value: Any, src: str | None, where: str = "") -> Any:
    def num(v: Any, what: str = where) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(name, f"expected a number{what}, got {_brief(v)}", src)
        try:
            f = float(v)
        except OverflowError:  # an integer beyond float64
            f = math.inf
        if not math.isfinite(f):
            raise ParameterError(name, f"must be finite{what}, got {_brief(v)}", src)
        if abs(f) > MAX_MAGNITUDE:
            raise ParameterError(
                name,
                f"must be at most {MAX_MAGNITUDE:g} in magnitude{what} (SI units: m, kg, "
                f"m/s^2; degrees), got {f!r}",
                src,
            )
        return f

    if kind == "str":
        if not isinstance(value, str):
            raise ParameterError(name, f"expected a string, got {_brief(value)}", src)
        return value
    if kind in ("pos", "nonneg", "real"):
        v = num(value)
        if kind == "pos" and v <= 0:
            raise ParameterError(name, f"must be positive{where}, got {v!r}", src)
        if kind == "pos" and v < MIN_POSITIVE:
            raise ParameterError(name, f"must be at least {MIN_POSITIVE:g}{where}, got {v!r}", src)
        if kind == "nonneg" and v < 0:
            raise ParameterError(name, f"must not be negative{where}, got {v!r}", src)
        return v
    if not isinstance(value, list):
        raise ParameterError(
            name, f"expected a list of {N_LIMBS} entries, got {_brief(value)}", src
        )
    if len(value) != N_LIMBS:
        raise ParameterError(
            name, f"expected {N_LIMBS} entries (one per limb), got {len(value)}", src
        )
    if kind == "limbs":
        return tuple(num(v, f" (limb {k + 1})") for k, v in enumerate(value))
    if kind == "points":
        out = []
        for k, p in enumerate(value):
            if not isinstance(p, list) or len(p) != 3:
                raise ParameterError(
                    name, f"limb {k + 1}: expected [x, y, z], got {_brief(p)}", src
                )
            out.append(tuple(num(v, f" (limb {k + 1})") for v in p))
        return tuple(out)
    if kind == "platforms":
        for k, p in enumerate(value):
            if p not in PLATFORMS:
                raise ParameterError(
                    name, f"limb {k + 1}: expected 'upper' or 'lower', got {_brief(p)}", src
                )
        return tuple(value)
    raise AssertionError(kind)  # pragma: no cover


def _brief(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a hostile value may be huge or deep)."""
    try:
        text = repr(value)
    except (RecursionError, ValueError):  # ValueError: an int too long to print
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 1] + "…"


def parameters_from_dict(data: dict[str, Any], source: str | None = None) -> RobotParameters:
    """Validate a nested dict (the TOML's structure) and build :class:`RobotParameters`.

    Raises:
        ParameterError: naming the field and the reason (missing, unknown, non-finite,
            negative, out of range, wrong count of limbs, inconsistent, or a geometry that
            cannot reach :data:`HOME_POSE`).
    """
    if not isinstance(data, dict):
        raise ParameterError("<root>", "expected a table", source)
    for key in data:
        if (
            key not in _SCHEMA
            and key not in _SCHEMA[""]
            and key not in _OPTIONAL_SECTIONS
            and key not in _OPTIONAL
        ):
            raise ParameterError(key, "unknown field", source)
    vals: dict[str, Any] = {}
    for section, keys in _SCHEMA.items():
        table = data if section == "" else data.get(section)
        if section and table is None:
            raise ParameterError(section, "missing section", source)
        if section and not isinstance(table, dict):
            raise ParameterError(section, "expected a table", source)
        for key in table if section else ():
            if key not in keys:
                raise ParameterError(f"{section}.{key}", "unknown field", source)
        for key, kind in keys.items():
            name = f"{section}.{key}" if section else key
            if key not in table:
                raise ParameterError(name, "missing", source)
            vals[name] = _check_value(name, kind, table[key], source)

    deg = math.pi / 180.0
    base = BaseParameters(
        joint_centres=vals["base.joint_centres"],
        alpha=tuple(v * deg for v in vals["base.alpha_deg"]),
        beta=tuple(v * deg for v in vals["base.beta_deg"]),
    )
    arms = ArmParameters(**{k: vals[f"arms.{k}"] for k in _SCHEMA["arms"]})
    plat_vals = {k: vals[f"platform.{k}"] for k in _SCHEMA["platform"]}
    plat_vals["attachment_angle"] = tuple(v * deg for v in plat_vals.pop("attachment_angle_deg"))
    platform = PlatformParameters(**plat_vals)

    if platform.shaft_mass >= platform.lower_mass:
        raise ParameterError(
            "platform.shaft_mass",
            f"must be less than platform.lower_mass ({platform.lower_mass}), "
            f"got {platform.shaft_mass}",
            source,
        )
    if not ("upper" in platform.limb_platform and "lower" in platform.limb_platform):
        raise ParameterError(
            "platform.limb_platform",
            "each sub-platform needs at least one limb, or φ is not controllable",
            source,
        )
    for k, p in enumerate(base.joint_centres):
        if p[2] != 0.0:
            raise ParameterError(
                "base.joint_centres", f"limb {k + 1}: A_i must lie in the base plane z = 0", source
            )
    params = RobotParameters(
        name=vals["name"],
        base=base,
        arms=arms,
        platform=platform,
        gravity=vals["environment.gravity"],
        source=source,
        actuators=_optional_section(data, "actuators", ActuatorParameters, source),
        payload=_optional_section(data, "payload", PayloadParameters, source),
        interference=_interference(data, source),
    )
    check_home_pose(params)
    return params


def _interference(data: dict[str, Any], source: str | None) -> InterferenceParameters | None:
    """The optional ``[interference]`` section (None if absent), every key required in it."""
    table = data.get("interference")
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ParameterError("interference", "expected a table", source)
    keys = _OPTIONAL["interference"]
    for key in table:
        if key not in keys:
            raise ParameterError(f"interference.{key}", "unknown field", source)
    vals = {}
    for key, kind in keys.items():
        if key not in table:
            raise ParameterError(f"interference.{key}", "missing", source)
        vals[key] = _check_value(f"interference.{key}", kind, table[key], source)
    if not vals["screw_travel"] > vals["min_gap"]:
        raise ParameterError(
            "interference.screw_travel",
            f"must exceed interference.min_gap ({vals['min_gap']:g} m), "
            f"got {vals['screw_travel']:g} m",
            source,
        )
    return InterferenceParameters(**vals)


def home_reach(params: RobotParameters, chi=HOME_POSE) -> np.ndarray:
    """Reach margin of every limb at pose χ, (4,): ≥ 0 iff the limb reaches it.

    The closed form of the inverse kinematics (``KinematicModel.inverse_kinematics``) in
    numpy: with d = R_iᵀ(C_i − A_i), K = (‖d‖² + b² − l²)/(2b) and ρ² = d_x² + d_y², eq (1)
    has a solution θ_i iff the margin 1 − K²/ρ² is ≥ 0.
    """
    d = _limb_offsets(params, chi)
    b, l_len = params.arms.inner_length, params.arms.rod_length
    K = (np.sum(d * d, axis=1) + b**2 - l_len**2) / (2 * b)
    rho2 = d[:, 0] ** 2 + d[:, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 - K**2 / rho2


def _limb_offsets(params: RobotParameters, chi) -> np.ndarray:
    """d_i = R_iᵀ(C_i − A_i) at pose χ, (4, 3) [m]: each attachment point in its limb's frame."""
    x, y, z, phi = (float(v) for v in chi)
    lift = params.platform.height_offset + params.pitch * phi
    c = np.array([x, y, z]) + params.c + np.outer(params.on_upper * lift, (0.0, 0.0, 1.0))
    return np.einsum("kji,kj->ki", params.R, c - params.a)


def check_home_pose(params: RobotParameters) -> None:
    """Refuse a robot that cannot reach :data:`HOME_POSE` in the working assembly mode.

    Raises:
        ParameterError: naming the geometry: the limb and its lengths b and l against the
            distances from its attachment point to its elbow circle, or the sub-platforms'
            offset Δz0 against :attr:`RobotParameters.gap_limits`.
    """
    src = params.source
    home = "(" + ", ".join(f"{v:g}" for v in HOME_POSE) + ")"
    margin = home_reach(params)
    bad = np.flatnonzero(~(margin >= 0))
    if not bad.size:
        _check_gap(params, src)
        return
    k = int(bad[0])
    b, l_len = params.arms.inner_length, params.arms.rod_length
    d = _limb_offsets(params, HOME_POSE)[k]
    rho = math.hypot(d[0], d[1])
    near = math.sqrt(max(float(d @ d) + b * b - 2 * b * rho, 0.0))
    far = math.sqrt(float(d @ d) + b * b + 2 * b * rho)
    rod = "short" if l_len < near else "long"
    raise ParameterError(
        "geometry",
        f"limb {k + 1} cannot reach the home pose chi = {home} [m, m, m, rad]: its rod "
        f"(arms.rod_length = {l_len:g} m) is too {rod}: its attachment point C_{k + 1} is "
        f"{near:.4g} to {far:.4g} m from the points of its elbow circle (arms.inner_length = "
        f"{b:g} m about base.joint_centres[{k}]); are the lengths in metres?",
        src,
    )


def _check_gap(params: RobotParameters, src: str | None) -> None:
    """The home pose's gap dz0 must be positive and within the interference limits: a
    non-positive dz0 is the platform's fault, limits that exclude a valid dz0 their own."""
    dz0 = params.platform.height_offset
    if not (dz0 > 0 and dz0 < params.arms.rod_length):
        raise ParameterError(
            "platform.height_offset",
            f"the upper sub-platform must sit above the lower one by less than a rod length "
            f"(0 < dz0 < arms.rod_length = {params.arms.rod_length:g} m), got {dz0:g} m",
            src,
        )
    g_min, g_max = params.gap_limits
    if not (g_min < dz0 < g_max):
        raise ParameterError(
            "interference",
            f"the home pose's gap dz0 = platform.height_offset = {dz0:g} m must lie within "
            f"the interference limits (min_gap = {g_min:g} m, screw_travel = {g_max:g} m)",
            src,
        )


def load_robot(path: str | Path | None = None) -> RobotParameters:
    """Load and validate a robot parameter file (TOML); the default robot if ``path`` is None.

    Raises:
        ParameterError: if the file is missing, not UTF-8, not TOML, any field is invalid,
            or the robot cannot reach :data:`HOME_POSE` (naming the geometry).
    """
    if path is not None:
        check_path_type(path, "robot parameter file")
    p = DEFAULT_ROBOT_FILE if path is None else Path(path)
    data = parse_text_input(p, tomllib.loads, kind="TOML")
    return parameters_from_dict(data, source=str(p))


def dataclass_field_names(cls: type) -> list[str]:
    """Names of a parameter dataclass's fields (for documentation and tests)."""
    return [f.name for f in fields(cls)]
