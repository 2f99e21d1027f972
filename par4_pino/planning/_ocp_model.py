"""The optimal-control problems' per-node model: joint torque and speed of a task-space
motion, on the exact closed chain, compiled once with its exact derivatives.

χ, χ̇, χ̈ → (τ, θ̇): θ = IK(χ) in closed form (elbow-out branch, eq 1 satisfied identically),
θ̇ = J⁻¹χ̇, θ̈ = J⁻¹(χ̈ − J̇θ̇) (eq 5), τ = ID(χ, θ, θ̇, θ̈) of the chosen model (the exact
closed chain by default). IPOPT needs the Jacobian and the Hessian of this map; CasADi
differentiates it symbolically and the library carries ``jac_`` and ``jac_jac_`` entries so
that :func:`casadi.external` hands the compiled derivatives to the NLP (no finite
differences anywhere).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca

__all__ = ["NODE_FUNCTION", "margin_function", "node_function"]

#: Name of the per-node function in the compiled library.
NODE_FUNCTION = "ocp_node"
#: Compiler flags: the Hessian has ~3e5 instructions; -O1 keeps the one-off build near
#: a minute (a few on a loaded machine) at ~2x the speed of -O0 code.
_FLAGS = ("-O1",)


def _symbolic(robot: Any, model: str) -> ca.Function:
    kin = robot.kinematic_model
    dyn = robot.symbolic_model(model)
    x, dx, ddx = (ca.SX.sym(n, 4) for n in ("chi", "dchi", "ddchi"))
    th, dth, ddth, _ = kin.joint_motion(x, dx, ddx)
    tau = dyn.inverse_dynamics(th, dth, ddth, chi=x)
    return ca.Function(
        NODE_FUNCTION,
        [x, dx, ddx],
        [ca.vertcat(tau, dth)],
        ["chi", "dchi", "ddchi"],
        ["out"],
        {"cse": True},
    )


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    args = fn.sx_in()
    return ca.Function(name, args, fn.call(args), fn.name_in(), fn.name_out(), {"cse": True})


def node_function(robot: Any, model: str = "complete") -> ca.Function:
    """(chi, dchi, ddchi) → out = [τ (4) N m; θ̇ (4) rad/s], with its derivatives compiled
    (cached per robot and model in the robot's cache), or symbolic for a robot made with
    ``compiled=False`` or where nothing can be compiled."""
    cache = robot.__dict__.setdefault("_ocp_node_functions", {})
    if model in cache:
        return cache[model]
    fn = _symbolic(robot, model)
    if not getattr(robot, "_compiled", True):
        cache[model] = fn
        return fn
    out = _load_indexed(fn, robot, model)
    if out is None:
        out = _compile(fn, robot, model)
    cache[model] = out
    return out


def _index_path(fn: ca.Function, robot: Any, model: str):
    """Where the quick index of this node function's library lives: keyed by the function
    itself (its derivatives follow from it), so that a process need not rebuild the
    symbolic Hessian (~15 s) only to find the compiled library."""
    import json

    from ..codegen.cache import cache_directory
    from ..codegen.library import digest

    key = digest([ca.__version__, json.dumps(list(_FLAGS)), fn.serialize()])
    name = f"par4_ocp_{robot.params.fingerprint()}_{model}"
    return cache_directory(robot._cache_dir) / f"{name}-{key}.index.json"


def _load_indexed(fn: ca.Function, robot: Any, model: str) -> ca.Function | None:
    """The compiled node function through its index, or None (no index, or the library
    it names is missing, changed or does not match ``fn``'s interface)."""
    import hashlib
    import json

    try:
        index = _index_path(fn, robot, model)
        meta = json.loads(index.read_text())
        so = Path(meta["path"])
        if hashlib.sha256(so.read_bytes()).hexdigest() != meta["sha256"]:
            return None
        out = ca.external(NODE_FUNCTION, str(so))
    except (OSError, ValueError, KeyError, RuntimeError):
        return None
    same = (out.name_in(), out.name_out()) == (fn.name_in(), fn.name_out()) and all(
        out.sparsity_in(i) == fn.sparsity_in(i) for i in range(fn.n_in())
    )
    return out if same and out.sparsity_out(0) == fn.sparsity_out(0) else None


def _compile(fn: ca.Function, robot: Any, model: str) -> ca.Function:
    import hashlib
    import json
    import os

    from ..codegen import compile_functions

    jac = _renamed(fn.jacobian(), "jac_" + NODE_FUNCTION)
    hess = _renamed(jac.jacobian(), "jac_jac_" + NODE_FUNCTION)
    lib = compile_functions(
        {f.name(): f for f in (fn, jac, hess)},
        name=f"par4_ocp_{robot.params.fingerprint()}_{model}",
        cache_dir=robot._cache_dir,
        flags=_FLAGS,
    )
    out = lib[NODE_FUNCTION]
    if lib.compiled and lib.path is not None:
        try:  # the quick index (atomic: a reader sees the old file or the new one)
            index = _index_path(fn, robot, model)
            sha = hashlib.sha256(Path(lib.path).read_bytes()).hexdigest()
            tmp = index.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps({"path": str(lib.path), "sha256": sha}))
            os.replace(tmp, index)
        except OSError:
            pass
    return out


def margin_function(robot: Any) -> ca.Function:
    """chi → margin (4): the closed-form IK's reach margin 1 − (K/ρ)² (≥ 0: reachable)."""
    kin = robot.kinematic_model
    _, m = kin.inverse_kinematics(kin.chi)
    return ca.Function("ocp_margin", [kin.chi], [m], ["chi"], ["margin"], {"cse": True})
