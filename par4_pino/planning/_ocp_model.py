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
    tau = dyn.inverse_dynamics(x, th, dth, ddth)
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
    cache[model] = out
    return out


def margin_function(robot: Any) -> ca.Function:
    """chi → margin (4): the closed-form IK's reach margin 1 − (K/ρ)² (≥ 0: reachable)."""
    kin = robot.kinematic_model
    _, m = kin.inverse_kinematics(kin.chi)
    return ca.Function("ocp_margin", [kin.chi], [m], ["chi"], ["margin"], {"cse": True})
