"""The result of a closed-loop simulation: time series (time first) and what produced them."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_open
from .._versions import versions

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

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (.npz with the metadata as JSON), atomically."""
        path = Path(path)
        meta = {
            k: getattr(self, k) for k in ("controller", "plant", "settings", "timing", "versions")
        }
        with atomic_open(path, "wb", encoding=None) as fh:
            arrays = {k: getattr(self, k) for k in ARRAYS}
            arrays.update(
                {k: getattr(self, k) for k in OPTIONAL_ARRAYS if getattr(self, k) is not None}
            )
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Raises:
            ValueError: if the file is not a saved simulation result.
        """
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in ARRAYS}
                arrays.update({k: data[k] for k in OPTIONAL_ARRAYS if k in data.files})
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{path}: not a par4_pino simulation result ({exc})") from None
        return cls(**arrays, **meta)
