r"""Pinocchio's own algorithms on CasADi symbols, for any tree model: the tree functions.

A small C++ program shipped with the package (``pinocchio_casadi.cpp``, on the headers of the
``pin`` wheel) runs Pinocchio's templated algorithms on ``casadi::SX`` and saves them as
CasADi Functions: ``tree_mass_matrix``, ``tree_bias``, ``tree_gravity``, ``tree_rnea``,
``tree_frames``, ``tree_regressor``, ``tree_energy``. :func:`generator` compiles the program
once (cached, ~2 minutes); :func:`tree_functions` runs it on a serialised model (cached by
its bytes: a new robot needs no new C++ build). Without a compiler or the headers both raise
:class:`~par4_pino.codegen.ToolchainUnavailableError`.

The functions' ports and the caching: docs/theory.md, §The exact model (Module notes:
``par4_pino.complete.generator``).
"""

from __future__ import annotations

import json
import platform
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import pinocchio as pin

from ..codegen.cache import (
    Artefact,
    cache_directory,
    cached_build,
    read_sidecar,
    sha256_file,
    sha256_tree,
)
from ..codegen.errors import ToolchainUnavailableError
from ..codegen.library import digest
from ..codegen.program import Program, build_program
from ..codegen.toolchain import run_compiler
from .constraints import frame_index

__all__ = [
    "GENERATOR_FLAGS",
    "GENERATOR_SOURCE",
    "TREE_FUNCTIONS",
    "TreeFunctions",
    "generator",
    "toolchain_paths",
    "tree_functions",
]

#: The generator's C++ source (package data).
GENERATOR_SOURCE = Path(__file__).with_name("pinocchio_casadi.cpp")
GENERATOR_NAME = "par4_tree_generator"
#: Compiler flags of the generator. ``-O1``: measured 1 min 58 s and 4.4 GB peak on 2 cores
#: (``-O0`` was no faster and no smaller); the program runs for ~0.3 s per model, so more
#: optimisation buys nothing. The Boost MPL/Fusion limits are those Pinocchio is built with.
GENERATOR_FLAGS: tuple[str, ...] = (
    "-std=c++17",
    "-O1",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    "-Wno-deprecated-declarations",
)
_LIBRARIES = ("pinocchio_default", "boost_serialization", "casadi")
#: The Functions every tree function set holds.
TREE_FUNCTIONS = (
    "tree_bias",
    "tree_energy",
    "tree_frames",
    "tree_gravity",
    "tree_mass_matrix",
    "tree_regressor",
    "tree_rnea",
)
_FORMAT = "par4_pino.tree_functions/1"
#: Longest one run of the generator may take [s] (it takes ~0.3 s for the 28-DoF tree).
RUN_TIMEOUT = 600.0


# ------------------------------------------------------------------------------- toolchain
@dataclass(frozen=True)
class ToolchainPaths:
    """Where the installed wheels keep what the generator is compiled against.

    Attributes:
        include_dirs: Pinocchio (+ Boost, from the cmeel prefix), CasADi and its Eigen.
        library_dirs: the directories of libpinocchio_default/libboost_serialization and of
            libcasadi (also written as rpaths).
    """

    include_dirs: tuple[Path, ...]
    library_dirs: tuple[Path, ...]


def _cmeel_prefix() -> Path | None:
    """The cmeel prefix holding Pinocchio's headers: the first parent of the ``pinocchio``
    Python package with ``include/pinocchio`` (the wheel installs the package below it)."""
    for parent in Path(pin.__file__).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir():
            return parent
    return None


def toolchain_paths() -> ToolchainPaths:
    """Include and library directories of the installed ``pin`` and ``casadi`` wheels.

    Raises:
        ToolchainUnavailableError: the headers (``pinocchio/autodiff/casadi.hpp``,
            ``casadi/casadi.hpp``, Eigen) or the libraries are not installed, naming what is
            missing.
    """
    prefix = _cmeel_prefix()
    cas = Path(ca.__file__).resolve().parent
    missing = []
    if prefix is None:
        missing.append(f"Pinocchio's C++ headers (no include/pinocchio above {pin.__file__})")
        prefix = Path("/nonexistent")
    checks = {
        prefix / "include" / "pinocchio" / "autodiff" / "casadi.hpp": "Pinocchio's CasADi header",
        cas / "include" / "casadi" / "casadi.hpp": "CasADi's C++ headers",
        cas / "include" / "eigen3" / "Eigen" / "Core": "Eigen's headers",
    }
    missing += [f"{what} ({p})" for p, what in checks.items() if not p.is_file()]
    libdirs = []
    for lib, where in (
        ("pinocchio_default", prefix / "lib"),
        ("boost_serialization", prefix / "lib"),
        ("casadi", cas),
    ):
        if not any(where.glob(f"lib{lib}.so*")) and not any(where.glob(f"lib{lib}.dylib")):
            missing.append(f"lib{lib} (in {where})")
        if where not in libdirs:
            libdirs.append(where)
    if missing:
        raise ToolchainUnavailableError(
            "cannot build the Pinocchio-CasADi generator: missing " + "; ".join(missing)
        )
    return ToolchainPaths(
        include_dirs=(prefix / "include", cas / "include", cas / "include" / "eigen3"),
        library_dirs=tuple(libdirs),
    )


def generator(
    cache_dir: str | Path | None = None, *, compiler: str | None = None, show_progress: bool = True
) -> Program:
    """The compiled generator program (built once per toolchain, then cached).

    Args:
        cache_dir: artefact directory; default :func:`par4_pino.codegen.default_cache_dir`.
        compiler: C++ compiler command; default ``$CXX``, else c++, g++, clang++.
        show_progress: show progress on stderr during the build (or the wait for another
            process's build).

    Returns:
        The :class:`~par4_pino.codegen.program.Program`; its ``meta`` holds the build's
        ``compile_seconds`` and ``compile_max_rss_mb``.

    Raises:
        ToolchainUnavailableError: no C++ compiler, no headers, ``PAR4_NO_COMPILE`` set, or an
            unusable cache directory.
        CodegenError: the compilation fails (with the compiler's stderr).
    """
    paths = toolchain_paths()
    return build_program(
        GENERATOR_SOURCE,
        name=GENERATOR_NAME,
        include_dirs=paths.include_dirs,
        library_dirs=paths.library_dirs,
        libraries=_LIBRARIES,
        flags=GENERATOR_FLAGS,
        key_parts=(f"pinocchio {pin.__version__}", f"casadi {ca.__version__}"),
        cache_dir=cache_dir,
        compiler=compiler,
        show_progress=show_progress,
    )


# ------------------------------------------------------------------------------- functions
def _tree_function(key: str, doc: str) -> property:
    """A read-only attribute giving the tree Function ``key``."""
    return property(lambda self: self.functions[key], doc=doc)


@dataclass(frozen=True, eq=False)
class TreeFunctions:
    """The CasADi Functions of one tree model (their ports: docs/theory.md, §The exact model).

    Attributes:
        model_name: the Pinocchio model's name.
        nq, nv: configuration and velocity dimensions (nq exceeds nv by one per free-flyer:
            its orientation is a quaternion).
        frames: the frame names, in the column order of ``tree_frames``' p and γ.
        functions: name -> SX Function (:data:`TREE_FUNCTIONS`).
        key: content key of the set (model bytes, frames, generator).
        path: the cached directory of the saved Functions.
        meta: its sidecar (``n_instructions`` of each Function, generator run time).
    """

    model_name: str
    nq: int
    nv: int
    frames: tuple[str, ...]
    functions: dict[str, ca.Function] = field(repr=False)
    key: str = field(repr=False)
    path: Path = field(repr=False)
    meta: dict = field(repr=False, default_factory=dict)

    mass_matrix = _tree_function("tree_mass_matrix", "(q) -> M.")
    bias = _tree_function("tree_bias", "(q, v) -> b.")
    gravity = _tree_function("tree_gravity", "(q) -> g.")
    rnea = _tree_function("tree_rnea", "(q, v, a) -> tau.")
    frame_kinematics = _tree_function("tree_frames", "(q, v) -> p, J, gamma.")
    regressor = _tree_function("tree_regressor", "(q, v, a) -> Y.")
    energy = _tree_function("tree_energy", "(q, v) -> T, V.")

    def frame_column(self, name: str) -> int:
        """Column of frame ``name`` in p and γ (rows 3c..3c+2 of J).

        Raises:
            KeyError: the frame was not requested when the set was generated.
        """
        try:
            return self.frames.index(name)
        except ValueError:
            raise KeyError(
                f"frame {name!r} is not among the generated frames {list(self.frames)}"
            ) from None


def tree_functions(
    model: pin.Model,
    frames: Sequence[str],
    *,
    cache_dir: str | Path | None = None,
    compiler: str | None = None,
    show_progress: bool = True,
) -> TreeFunctions:
    """Pinocchio's algorithms on CasADi symbols for ``model`` (cached per model and frames).

    Args:
        model: the tree model (any joints Pinocchio serialises; code-made edits included).
        frames: names of the frames whose position, Jacobian and drift ``tree_frames``
            returns, in that order (duplicates are kept).
        cache_dir: artefact directory (as for :func:`generator`).
        compiler: C++ compiler command (as for :func:`generator`).
        show_progress: progress on stderr while the generator is built.

    Raises:
        KeyError: a frame is not in the model.
        ToolchainUnavailableError: the generator cannot be built here.
        CodegenError: building or running the generator fails (its stderr attached).
    """
    frames = tuple(str(f) for f in frames)
    for f in frames:
        frame_index(model, f)  # KeyError naming the frame
    program = generator(cache_dir, compiler=compiler, show_progress=show_progress)
    with tempfile.TemporaryDirectory(prefix="par4-model-") as tmp:
        model_bin = Path(tmp) / "model.bin"
        model.saveToBinary(str(model_bin))
        model_sha = sha256_file(model_bin)
        key = digest([_FORMAT, program.key, model_sha, json.dumps(list(frames))])
        name = f"tree_{_safe(model.name)}"
        art = Artefact.at(cache_directory(cache_dir), name, key)

        def load() -> tuple[TreeFunctions | None, str]:
            meta, why = read_sidecar(art, key, ("files", sha256_tree))
            if meta is None:
                return None, why
            try:
                fns = {n: ca.Function.load(str(art.path / f"{n}.casadi")) for n in TREE_FUNCTIONS}
            except RuntimeError as exc:
                return None, f"casadi.Function.load failed: {exc}"
            tf = TreeFunctions(
                model_name=model.name,
                nq=int(model.nq),
                nv=int(model.nv),
                frames=frames,
                functions=fns,
                key=key,
                path=art.path,
                meta=meta,
            )
            return tf, ""

        def build(scratch: Path) -> tuple[Path, dict]:
            out = scratch / "functions"
            out.mkdir()
            cmd = [str(program.path), str(model_bin), str(out), *frames]
            run = run_compiler(
                cmd,
                cwd=scratch,
                timeout=RUN_TIMEOUT,
                what=f"the tree functions of {model.name!r}",
                show=f"par4_pino: generating the complete model of {model.name!r} (once per robot)",
                show_after=5.0,
                failure=f"the generator failed on model {model.name!r}",
            )
            counts = {}
            for line in run.stdout.splitlines():
                parts = line.split()
                if len(parts) == 3 and parts[0] == "wrote":
                    counts[parts[1]] = int(parts[2])
            if sorted(counts) != sorted(TREE_FUNCTIONS):
                raise run.error(
                    f"the generator wrote {sorted(counts)}, expected {list(TREE_FUNCTIONS)}"
                )
            meta = {
                "format": _FORMAT,
                "key": key,
                "model": model.name,
                "model_sha256": model_sha,
                "nq": int(model.nq),
                "nv": int(model.nv),
                "frames": list(frames),
                "generator": str(program.path),
                "generator_key": program.key,
                "pinocchio_version": pin.__version__,
                "casadi_version": ca.__version__,
                "machine": platform.machine(),
                "run_seconds": round(run.seconds, 3),
                "n_instructions": counts,
                "files": sha256_tree(out),
            }
            return out, meta

        return cached_build(art, load, build, what=f"tree functions of {model.name!r}")


def _safe(name: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return out or "model"
