"""The result of a closed-loop simulation: time series (time first) and what produced them."""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._deps import require
from .._io import atomic_open
from .._versions import versions
from ..errors import MissingDependencyError, Par4Error

ARRAYS = (
    "t",
    "theta",
    "dtheta",
    "theta_d",
    "dtheta_d",
    "tau",
    "tau_command",
    "tau_d",
    "disturbance",
    "kp",
    "kd",
)
#: Arrays of results saved since the end-effector error (older files load without them).
OPTIONAL_ARRAYS = ("chi", "chi_d")


#: Unit of each array of :data:`ARRAYS` (the CSV header and the data frame's columns).
UNITS = {
    "t": "s",
    "theta": "rad",
    "dtheta": "rad/s",
    "theta_d": "rad",
    "dtheta_d": "rad/s",
    "tau": "N m",
    "tau_command": "N m",
    "tau_d": "N m",
    "disturbance": "N m",
    "kp": "N m/rad",
    "kd": "N m s/rad",
}
#: Columns of the poses χ, χ_d in a CSV (:data:`OPTIONAL_ARRAYS`): their names and units.
POSE_COLUMNS = (("x", "m"), ("y", "m"), ("z", "m"), ("phi", "rad"))
#: The file formats of :meth:`SimulationResult.save`, by suffix.
FORMATS = {
    ".npz": "NumPy archive with the metadata",
    ".csv": "one row per sample, units in the header",
    ".parquet": "Apache Parquet (the 'dataframe' extra: pandas, pyarrow)",
}


class ResultFormatError(Par4Error, ValueError):
    """A result file's format is not one of :data:`FORMATS`, or not a saved result."""


#: The name this error had here before :class:`~par4_pino.errors.MissingDependencyError`.
MissingExtraError = MissingDependencyError


#: The metadata of a saved result: name -> its type (the first three are required).
_META = {"controller": dict, "plant": str, "settings": dict, "timing": dict, "versions": dict}


def _check_loaded(path: str | Path, arrays: dict[str, Any], meta: Any) -> None:
    """ResultFormatError unless the arrays and metadata read back are a result's: the
    metadata's fields and types, real arrays, t (N,) strictly increasing, the others (N, n)
    with one n (the poses (N, 4)), every number finite."""

    def bad(reason: str) -> ResultFormatError:
        return ResultFormatError(f"{path}: not a par4_pino simulation result ({reason})")

    if not isinstance(meta, dict):
        raise bad(f"its metadata is a {type(meta).__name__}, not a table")
    for name, kind in _META.items():
        if name in ("controller", "plant", "settings") and name not in meta:
            raise bad(f"no {name!r} in its metadata")
        if name in meta and not isinstance(meta[name], kind):
            raise bad(f"metadata {name!r} is a {type(meta[name]).__name__}")
    if set(meta) - set(_META):
        raise bad(f"unknown metadata {sorted(set(meta) - set(_META))[0]!r}")
    for name, a in arrays.items():
        if a.dtype.kind not in "iuf":
            raise bad(f"{name} holds {a.dtype} values, not numbers")
        if not np.isfinite(a).all():
            raise bad(f"{name} holds NaN or inf")
    t = arrays["t"]
    if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
        raise bad("t is not two or more strictly increasing times")
    n = arrays["theta"].shape[-1] if arrays["theta"].ndim == 2 else -1
    for name, a in arrays.items():
        want = (t.size, 4 if name in OPTIONAL_ARRAYS else n)
        if name != "t" and a.shape != want:
            raise bad(f"{name} has shape {a.shape}, expected {want}")


def result_format(path: str | Path) -> str:
    """The suffix of ``path`` if it is one of :data:`FORMATS`, else ResultFormatError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ResultFormatError(
            f"{path}: unknown result format {suffix or '(no suffix)'!r}; use one of "
            + ", ".join(FORMATS)
        )
    return suffix


def _pandas(what: str, parquet: bool = False):
    pandas = require("pandas", package="pandas", extra="dataframe", needed_by=what)
    if parquet:
        require("pyarrow", package="pyarrow", extra="dataframe", needed_by=what)
    return pandas


def check_result_format(path: str | Path) -> str:
    """:func:`result_format`, and the optional library the format needs is installed
    (checked before a run, so a run is not lost at the end)."""
    suffix = result_format(path)
    if suffix == ".parquet":
        _pandas(f"writing {path}", parquet=True)
    return suffix


def _csv_identity(path: Path) -> tuple[str, str]:
    """(controller, plant) of a result CSV from the run file ``par4 simulate`` writes beside
    it (``PATH.settings.toml``), else ``("unknown", "unknown")``."""
    import tomllib

    try:
        run = tomllib.loads(Path(f"{path}.settings.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return "unknown", "unknown"
    names = [run.get(k) for k in ("controller", "plant")]
    return tuple(n if isinstance(n, str) else "unknown" for n in names)  # type: ignore[return-value]


def plain(obj: Any) -> Any:
    """``obj`` as JSON would give it back (tuples as lists), so results compare after a load."""
    return json.loads(json.dumps(obj))


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run. Arrays are time-first: ``t`` (N,), the others (N, n), n joints.

    Attributes:
        t: sample times [s].
        theta, dtheta: measured joint angles and rates [rad, rad/s].
        theta_d, dtheta_d: reference [rad, rad/s].
        tau: torque applied after saturation [N m]; ``tau_command`` before it.
        tau_d: offline feedforward (eq 31) [N m] (zero for CTC, which does not use it).
        disturbance: the un-modelled uncertainty f of eq (50) acting on the plant [N m].
        kp, kd: the gains in effect (fuzzy-tuned for TFFPD).
        controller: the controller's settings; plant: its name; settings: the simulation's.
        timing: wall-clock figures (``controller_s_per_step``: online cost per control step).
        versions: of Python and the libraries.
        chi: the plant's pose χ = (x, y, z, φ) = FK(θ) at each sample [m, rad], (N, 4).
        chi_d: the reference pose χ_d [m, rad], (N, 4).
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    tau: np.ndarray
    tau_command: np.ndarray
    tau_d: np.ndarray
    disturbance: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    controller: dict[str, Any]
    plant: str
    settings: dict[str, Any]
    timing: dict[str, float] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=versions)
    chi: np.ndarray | None = None
    chi_d: np.ndarray | None = None

    def __post_init__(self):
        for k in ("controller", "settings", "timing", "versions"):
            object.__setattr__(self, k, plain(getattr(self, k)))

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = θ − θ_d (eq 27), (N, n) [rad]."""
        return self.theta - self.theta_d

    @property
    def ee_position_error(self) -> np.ndarray | None:
        """|p − p_d|, the end-effector's position error (the lower sub-platform's centre,
        the plant's FK(θ) against the reference), (N,) [m]; None without poses."""
        if self.chi is None or self.chi_d is None:
            return None
        return np.linalg.norm(self.chi[:, :3] - self.chi_d[:, :3], axis=1)

    @property
    def ee_rotation_error(self) -> np.ndarray | None:
        """φ − φ_d, the end-effector's rotation error, (N,) [rad]; None without poses."""
        if self.chi is None or self.chi_d is None:
            return None
        return self.chi[:, 3] - self.chi_d[:, 3]

    @property
    def derror(self) -> np.ndarray:
        """ė = θ̇ − θ̇_d, (N, n) [rad/s]."""
        return self.dtheta - self.dtheta_d

    @property
    def name(self) -> str:
        """``controller/plant``."""
        return f"{self.controller['name']}/{self.plant}"

    def metrics(self, **kwargs) -> Any:
        """The metrics of §V (see :func:`par4_pino.simulation.metrics.compute_metrics`)."""
        from .metrics import compute_metrics

        return compute_metrics(self, **kwargs)

    def columns(self) -> dict[str, np.ndarray]:
        """Every sampled array as one column per joint, named with its unit:
        ``"t [s]"``, ``"theta1 [rad]"`` ... ``"kd4 [N m s/rad]"`` (the CSV header)."""
        out: dict[str, np.ndarray] = {}
        for k in ARRAYS:
            a = np.asarray(getattr(self, k), dtype=float)
            if a.ndim == 1:
                out[f"{k} [{UNITS[k]}]"] = a
            else:
                out.update({f"{k}{j + 1} [{UNITS[k]}]": a[:, j] for j in range(a.shape[1])})
        for k in OPTIONAL_ARRAYS:  # the poses, when the run recorded them
            a = getattr(self, k)
            if a is not None:
                suffix = k[3:]  # "" for chi, "_d" for chi_d
                out.update({f"{c}{suffix} [{u}]": a[:, j] for j, (c, u) in enumerate(POSE_COLUMNS)})
        return out

    def to_dataframe(self) -> Any:
        """The samples as a :class:`pandas.DataFrame`, one row per sample, the columns of
        :meth:`columns` (units in the names); the metadata in ``DataFrame.attrs``.

        Raises:
            MissingDependencyError: pandas is not installed (the ``dataframe`` extra).
        """
        pandas = _pandas("SimulationResult.to_dataframe()")
        frame = pandas.DataFrame(self.columns())
        frame.attrs.update(self._meta())
        return frame

    def _meta(self) -> dict[str, Any]:
        return {
            k: getattr(self, k) for k in ("controller", "plant", "settings", "timing", "versions")
        }

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` atomically, in the format of its suffix
        (:data:`FORMATS`): ``.npz`` (arrays and the metadata as JSON; :meth:`load` reads it
        back exactly), ``.csv`` (the columns of :meth:`columns`, one row per sample, numbers
        round-trip exactly; no metadata), ``.parquet`` (the data frame, metadata in the
        schema's ``par4_pino`` key).

        Raises:
            ResultFormatError: another suffix. MissingDependencyError: .parquet without pandas and
            pyarrow. OutputError: the file cannot be written.
        """
        path = Path(path)
        suffix = check_result_format(path)
        if suffix == ".npz":
            with atomic_open(path, "wb", encoding=None) as fh:
                arrays = {k: getattr(self, k) for k in ARRAYS}
                arrays.update(
                    {k: getattr(self, k) for k in OPTIONAL_ARRAYS if getattr(self, k) is not None}
                )
                np.savez(fh, meta=np.array(json.dumps(self._meta())), **arrays)
        elif suffix == ".csv":
            cols = self.columns()
            data = np.column_stack(list(cols.values())) + 0.0  # no -0.0
            with atomic_open(path, "w", newline="") as fh:
                fh.write(",".join(cols) + "\n")
                fh.writelines(",".join(map(repr, row)) + "\n" for row in data.tolist())
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(self.to_dataframe(), preserve_index=False)
            table = table.replace_schema_metadata(
                {**(table.schema.metadata or {}), b"par4_pino": json.dumps(self._meta()).encode()}
            )
            with atomic_open(path, "wb", encoding=None) as fh:
                pq.write_table(table, fh)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save` (``.npz`` or ``.csv``; a CSV holds no
        metadata: controller and plant come from the run file ``PATH.settings.toml`` that
        ``par4 simulate --out`` writes beside it, else ``"unknown"``; the settings hold ``dt``).

        Raises:
            ResultFormatError (a ValueError): the file is not a saved simulation result, or
                not of a format :meth:`load` reads.
        """
        suffix = Path(path).suffix.lower()
        if suffix == ".csv":
            return cls._load_csv(Path(path))
        if suffix != ".npz":
            raise ResultFormatError(
                f"{path}: a simulation result is read from .npz or .csv "
                f"('par4 simulate --out'), not {suffix or 'a file without a suffix'}"
            )
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in ARRAYS}
                arrays.update({k: data[k] for k in OPTIONAL_ARRAYS if k in data.files})
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            reason = "object arrays" if "allow_pickle" in str(exc) else exc
            raise ResultFormatError(
                f"{path}: not a par4_pino simulation result ({reason})"
            ) from None
        _check_loaded(path, arrays, meta)
        return cls(**arrays, **meta)

    @classmethod
    def _load_csv(cls, path: Path) -> SimulationResult:
        def bad(reason: str) -> ResultFormatError:
            return ResultFormatError(
                f"{path}: not a simulation result CSV of 'par4 simulate --out' ({reason})"
            )

        try:
            with open(path, encoding="utf-8") as fh:
                header = fh.readline().strip().split(",")
                with warnings.catch_warnings():  # an empty file: said below, not warned
                    warnings.simplefilter("ignore", UserWarning)
                    data = np.loadtxt(fh, delimiter=",", ndmin=2)
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise bad(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
        index = {name: j for j, name in enumerate(header)}
        if data.shape[1] != len(header) or len(data) < 2:
            raise bad(f"{len(header)} header names, rows of {data.shape[1]}, {len(data)} rows")
        if not np.isfinite(data).all():
            raise bad("it holds NaN or inf")
        arrays = {}
        for k in ARRAYS:
            one = f"{k} [{UNITS[k]}]"
            if k == "t":  # the one column of its own; every other array is per joint
                if one not in index:
                    raise bad(f"no column {one!r}")
                arrays[k] = data[:, index[one]]
                continue
            names = [f"{k}{j} [{UNITS[k]}]" for j in range(1, 5)]
            missing = [n for n in names if n not in index]
            if missing:
                raise bad(f"no column {missing[0]!r}")
            arrays[k] = data[:, [index[n] for n in names]]
        for k in OPTIONAL_ARRAYS:  # the poses: all four columns or none
            names = [f"{c}{k[3:]} [{u}]" for c, u in POSE_COLUMNS]
            if all(n in index for n in names):
                arrays[k] = data[:, [index[n] for n in names]]
        _check_loaded(path, arrays, {"controller": {}, "plant": "", "settings": {}})
        dt = float(np.round(arrays["t"][1] - arrays["t"][0], 12))
        controller, plant = _csv_identity(path)
        return cls(
            **arrays,
            controller={"name": controller},
            plant=plant,
            settings={"dt": dt},
            versions={},
        )
