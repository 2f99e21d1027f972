"""Runs as files: the TOML run file of ``par4 simulate --config`` and ``par4 optimize --config``.

A run file holds the settings of one run, in the units of the command line (``robot``,
``controller``, ``plant``, ``engine``, ``model``, ``widths``, ``duration``, ``[gains]``,
``[limits]``, ``[trajectory]``, and the optimiser's keys). Every key is optional; an unknown
key, a value of the wrong type or out of range is a :class:`RunConfigError` naming the key
and the file. Options given on the command line override the file; the resolved settings are
written beside the result (:func:`dumps`, a run file again).

An annotated example with every key: docs/cli.md, §``par4 simulate`` (Module notes:
``par4_pino.cli.runconfig``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from par4_pino._io import parse_text_input
from par4_pino.cli._core import RunConfigError
from par4_pino.errors import InvalidTypeError

__all__ = ["FIELDS", "RunConfigError", "dumps", "load_run_config"]


#: The commands a key of the run file applies to.
_SIM, _OPT, _BOTH = ("simulate",), ("optimize",), ("simulate", "optimize")

#: key in the file (dotted for the tables) -> (argument name, kind, commands).
#: kinds: "str", "path" (relative to the file), "float", "int", "vec3".
FIELDS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "robot": ("robot", "path", _BOTH),
    "controller": ("controller", "str", _SIM),
    "plant": ("plant", "str", _BOTH),
    "engine": ("engine", "str", _SIM),
    "model": ("model", "model", _BOTH),
    "widths": ("widths", "path", _SIM),
    "duration": ("duration", "float", _BOTH),
    "trajectory_file": ("trajectory", "path", _SIM),
    "cycles": ("cycles", "int", _SIM),
    "dwell": ("dwell", "float", _SIM),
    "sim_time": ("sim_time", "float", _SIM),
    "initial_error": ("initial_error", "float", _BOTH),
    "initial_error_convention": ("initial_error_convention", "str", _SIM),
    "uncertainty": ("uncertainty", "float", _BOTH),
    "gains.kp": ("kp", "float", _SIM),
    "gains.kd": ("kd", "float", _SIM),
    "limits.torque": ("torque_limit", "float", _BOTH),
    "trajectory.start": ("start", "vec3", _BOTH),
    "trajectory.end": ("end", "vec3", _BOTH),
    "trajectory.lift": ("lift", "float", _BOTH),
    "trajectory.rotation": ("rotation", "float", _BOTH),
    "trajectory.phi0": ("phi0", "float", _BOTH),
    "trajectory.dt": ("dt", "float", _BOTH),
    "objective": ("objective", "str", _OPT),
    "iterations": ("iterations", "int", _OPT),
    "bats": ("bats", "int", _OPT),
    "seed": ("seed", "int", _OPT),
    "backend": ("backend", "str", _OPT),
    "workers": ("workers", "int", _OPT),
}
_TABLES = ("gains", "limits", "trajectory")


def _choices(dest: str, command: str) -> tuple[str, ...] | None:
    """The names a string key accepts (from the library's registries)."""
    if dest == "controller":
        from par4_pino.control import CONTROLLERS

        return tuple(CONTROLLERS)
    if dest == "plant":
        from par4_pino.simulation import PLANTS

        return tuple(PLANTS) if command == "simulate" else ("simplified", "complete")
    if dest == "engine":
        from par4_pino.simulation import ENGINES

        return (*ENGINES, "auto")
    if dest == "initial_error_convention":
        from par4_pino.kinematics import INITIAL_ERROR_CONVENTIONS

        return tuple(INITIAL_ERROR_CONVENTIONS)
    if dest == "objective":
        from par4_pino.optimisation.objective import FORMS

        return tuple(FORMS)
    if dest == "backend":
        from par4_pino.optimisation import BACKEND_NAMES

        return tuple(BACKEND_NAMES)
    return None


def _value(key: str, kind: str, raw: Any, command: str, base: Path, src: str) -> Any:
    def bad(reason: str) -> RunConfigError:
        return RunConfigError(key, reason, src)

    dest = FIELDS[key][0]
    if kind in ("str", "path", "model"):
        if not isinstance(raw, str) or not raw.strip():
            raise bad(f"expected a non-empty string, got {raw!r}")
        if kind == "path" or (kind == "model" and raw.lower().endswith(".json")):
            return str((base / Path(raw).expanduser()).resolve())
        names = _choices(dest, command) if kind == "str" else _model_names()
        if names is not None and raw.lower() not in names:
            more = ", or an identification.json" if kind == "model" else ""
            raise bad(f"unknown {dest} {raw!r}; choose one of {', '.join(names)}{more}")
        return raw.lower()
    if kind == "int":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise bad(f"expected an integer, got {raw!r}")
        return raw
    if kind == "float":
        return _number(raw, bad)
    if kind == "vec3":
        if not isinstance(raw, list) or len(raw) != 3:
            raise bad(f"expected 3 numbers [m], got {raw!r}")
        return tuple(_number(v, bad) for v in raw)
    raise AssertionError(kind)  # pragma: no cover


def _model_names() -> tuple[str, ...]:
    from par4_pino.robot import MODELS

    return tuple(MODELS)


def _number(raw: Any, bad) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        raise bad(f"expected a number, got {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise bad(f"must be finite, got {raw!r}")
    return value


def load_run_config(path: str | Path, command: str) -> dict[str, Any]:
    """The settings of the run file ``path`` for ``command`` (``"simulate"``,
    ``"optimize"``), by argument name (``torque_limit``, ``kp``, ``start``...).

    Checked as the robot file is: the file is UTF-8 TOML, every key is known and applies to
    ``command``, every value has its type, names are those of the library's registries,
    paths are resolved against the file's directory, and the trajectory and the simulation
    settings the values make are valid.

    Raises:
        RunConfigError: naming the key (``gains.kp``) and the file.
    """
    src = str(path)
    data = parse_text_input(path, tomllib.loads, kind="TOML", field="<run file>")
    base = Path(path).expanduser().resolve().parent
    flat: dict[str, Any] = {}
    for key, raw in data.items():
        if key in _TABLES:
            if not isinstance(raw, Mapping):
                raise RunConfigError(key, f"expected a table [{key}], got {raw!r}", src)
            flat.update({f"{key}.{k}": v for k, v in raw.items()})
        else:
            flat[key] = raw
    out: dict[str, Any] = {}
    for key, raw in flat.items():
        spec = FIELDS.get(key)
        if spec is None or command not in spec[2]:
            known = ", ".join(k for k, s in FIELDS.items() if command in s[2])
            what = "unknown key" if spec is None else f"does not apply to 'par4 {command}'"
            raise RunConfigError(key, f"{what}; the keys of a {command} run file: {known}", src)
        out[spec[0]] = _value(key, spec[1], raw, command, base, src)
    _check_meaning(out, src)
    return out


def _check_meaning(values: Mapping[str, Any], src: str) -> None:
    """The trajectory and the simulation settings the values make, checked by the library."""
    from par4_pino.simulation import SimulationSettings
    from par4_pino.trajectory import PickAndPlaceSpec

    by_dest = {spec[0]: key for key, spec in FIELDS.items()}
    for names, make in (
        (("start", "end", "lift", "rotation", "phi0", "duration", "dt"), PickAndPlaceSpec),
        (
            ("torque_limit", "initial_error", "uncertainty"),
            lambda torque_limit=100.0, initial_error=0.2, uncertainty=2.0: SimulationSettings(
                torque_limit=torque_limit, initial_offset=initial_error, uncertainty=uncertainty
            ),
        ),
    ):
        given = {n: values[n] for n in names if n in values}
        if not given:
            continue
        try:
            make(**given)
        except ValueError as exc:
            text = str(exc)
            key = next(
                (by_dest[n] for n in given if n in text), "/".join(by_dest[n] for n in given)
            )
            raise RunConfigError(key, text, src) from None
    for name in ("iterations", "bats", "seed", "workers"):
        if name in values and values[name] < (1 if name in ("bats", "workers") else 0):
            raise RunConfigError(
                name, f"must be at least {1 if name in ('bats', 'workers') else 0}", src
            )
    if "kp" in values and values["kp"] < 0 or "kd" in values and values["kd"] < 0:
        key = "gains.kp" if values.get("kp", 0) < 0 else "gains.kd"
        raise RunConfigError(key, "a gain must not be negative", src)


def merge(args: Any, config: Mapping[str, Any]) -> None:
    """Fill every argument of ``args`` left unset (None) on the command line from ``config``."""
    for dest, value in config.items():
        if getattr(args, dest, None) is None:
            setattr(args, dest, value)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InvalidTypeError(f"no TOML form for {value!r}")


def dumps(values: Mapping[str, Any], command: str, *, header: str = "") -> str:
    """The run file of ``values`` (by argument name; None: left out), loadable by
    :func:`load_run_config` for ``command``: what a run used, to re-run it."""
    by_dest = {spec[0]: key for key, spec in FIELDS.items() if command in spec[2]}
    top: list[str] = []
    tables: dict[str, list[str]] = {t: [] for t in _TABLES}
    for dest, value in values.items():
        key = by_dest.get(dest)
        if key is None or value is None:
            continue
        line_key = key.partition(".")[2] or key
        line = f"{line_key} = {_toml_value(value)}"
        (tables[key.partition(".")[0]] if "." in key else top).append(line)
    parts = [f"# {ln}" for ln in header.splitlines()] + top
    for name, lines in tables.items():
        if lines:
            parts += ["", f"[{name}]", *lines]
    return "\n".join(parts) + "\n"
