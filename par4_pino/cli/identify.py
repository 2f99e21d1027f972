"""``par4 excite`` and ``par4 identify``: the exciting trajectory, identification from data."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from par4_pino._io import (
    atomic_open,
    atomic_together,
    atomic_write_text,
    output_lock,
    parse_text_input,
)
from par4_pino.cli._core import (
    Context,
    UsageError,
    add_json,
    command,
    emit,
    finite_float,
    fmt_vec,
    to_plain,
    usage_errors,
    write_csv,
)
from par4_pino.errors import OutputError

_JOINTS = tuple(f"theta{k}" for k in range(1, 5))
#: Control period of the simulated data's closed loop [s] (the §V setting's).
CONTROL_PERIOD = 1e-4


def excitation_header() -> list[str]:
    """CSV header of ``par4 excite``: t, θ, θ̇, θ̈ with units."""
    head = ["t [s]"]
    for prefix, per in (("", ""), ("d", "/s"), ("dd", "/s^2")):
        head += [f"{prefix}{n} [rad{per}]" for n in _JOINTS]
    return head


class _DesignOption(argparse.Action):
    """Store the value, and note the option in ``namespace.design_options``: an option that
    designs the motion means nothing beside ``--excitation FILE``, which gives it."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        given = getattr(namespace, "design_options", ())
        namespace.design_options = (*given, option_string)


def _limit_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.identification import ExcitationLimits

    d = ExcitationLimits()
    g = p.add_argument_group("limits of the exciting trajectory (checked at every sample)")
    for flag, name, unit, text in (
        ("--torque-limit", "torque", "N m", "peak |tau| of the complete model per joint"),
        ("--speed-limit", "speed", "rad/s", "peak |dtheta| per joint"),
        ("--singularity-limit", "singularity", "", "largest cond of normalised J_chi, J_theta"),
        ("--range", "joint_range", "rad", "largest |theta - theta0| per joint"),
    ):
        g.add_argument(
            flag,
            type=finite_float,
            default=getattr(d, name),
            action=_DesignOption,
            metavar="X",
            help=f"{text}" + (f" [{unit}]" if unit else ""),
        )


def _design_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("the Fourier motion")
    for flag, kind, default, text in (
        ("--harmonics", int, 5, "harmonics per joint"),
        ("--period", finite_float, 2.0, "period T [s]"),
        ("--iterations", int, 60, "SLSQP iterations of the design"),
        ("--design-seed", int, 0, "seed of the design's start"),
    ):
        g.add_argument(flag, type=kind, default=default, action=_DesignOption, help=text)
    _limit_arguments(p)


def _limits(args):
    from par4_pino.identification import ExcitationLimits

    with usage_errors():
        return ExcitationLimits(
            torque=args.torque_limit,
            speed=args.speed_limit,
            singularity=args.singularity_limit,
            joint_range=args.range,
        )


def _design(ctx: Context, args, robot=None):
    from par4_pino.identification import design_excitation
    from par4_pino.identification.excitation import check_harmonics

    if args.iterations < 0:
        raise UsageError(f"--iterations must be a non-negative integer, got {args.iterations}")
    if args.design_seed < 0:
        raise UsageError(f"--design-seed must be a non-negative integer, got {args.design_seed}")
    with usage_errors():
        check_harmonics(args.harmonics, args.period, getattr(args, "dt", 1e-3))
    ctx.note(f"designing the exciting trajectory ({args.iterations} SLSQP iterations)")
    with usage_errors():
        return design_excitation(
            robot or ctx.robot,
            harmonics=args.harmonics,
            period=args.period,
            dt=getattr(args, "dt", 1e-3),
            periods=args.periods,
            limits=_limits(args),
            iterations=args.iterations,
            seed=args.design_seed,
        )


def _excite_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        metavar="FILE.csv",
        required=True,
        help="the sampled motion t, theta, dtheta, ddtheta (CSV); the Fourier coefficients "
        "and the design go to FILE.json beside it",
    )
    p.add_argument("--dt", type=finite_float, default=1e-3, help="sample time [s]")
    p.add_argument("--periods", type=int, default=5, help="periods written")
    _design_arguments(p)
    add_json(p)


@command("excite", _excite_arguments)
def excite(args: argparse.Namespace, ctx: Context) -> int:
    """An exciting trajectory for identification: a periodic Fourier joint motion.

    Five harmonics per joint (by default) of a 2 s period, at rest at the start of every
    period, optimised (SLSQP) for the condition number of the base regressor under the
    limits below, checked on the fine grid with the robot's forward kinematics, singularity
    measures and complete model. Writes the motion (t, theta, dtheta, ddtheta) as CSV and the
    Fourier coefficients, the condition number and the checks as JSON beside it; a summary
    goes to stdout (or the JSON with --json).
    """
    from par4_pino.identification import excitation_trajectory

    out = Path(args.out)
    sidecar = out.with_suffix(".json")
    if sidecar == out:
        raise UsageError(f"--out {out} must not end in .json (the coefficients go there)")
    if not out.parent.is_dir():
        raise OutputError(out, f"directory {out.parent} does not exist")
    if args.periods < 1:
        raise UsageError("--periods must be at least 1")
    robot = ctx.robot
    with output_lock(out):
        design = _design(ctx, args)
        tr = excitation_trajectory(robot, design.spec)
        data = {"robot": ctx.robot_info(), **design.to_dict(), "csv": str(out)}
        with atomic_together():  # the samples never without their coefficients
            with atomic_open(out, "w", newline="") as fh:
                write_csv(
                    fh,
                    excitation_header(),
                    (tr.t, tr.theta, tr.dtheta, tr.ddtheta),
                    time_step=design.spec.dt,
                )
            atomic_write_text(sidecar, json.dumps(to_plain(data), indent=2) + "\n")
    ctx.note(f"wrote {len(tr)} samples to {out} and the coefficients to {sidecar}")
    spec, rep = design.spec, design.report

    def text():
        yield (
            f"exciting trajectory: {spec.harmonics} harmonics of {spec.period:g} s "
            f"(bandwidth {spec.bandwidth:g} Hz), {spec.periods} periods at dt = {spec.dt:g} s"
        )
        yield (
            f"cond(Y_base), unit columns: {design.cond_start:.4g} at the start, "
            f"{design.cond:.4g} optimised (raw regressor: {design.cond_raw:.4g})"
        )
        yield f"SLSQP: {design.iterations} iterations, {design.seconds:.1f} s"
        yield f"peak |tau| [N m]     {fmt_vec(rep.peak_torque, '8.3f')}"
        yield f"peak |dtheta| [rad/s] {fmt_vec(rep.peak_speed, '8.3f')}"
        yield f"max cond J_chi, J_theta: {rep.max_cond_chi:.3g}, {rep.max_cond_theta:.3g}"

    return emit(ctx, args.json, data, text)


# ---------------------------------------------------------------------------------- identify
def _identify_arguments(p: argparse.ArgumentParser) -> None:
    from par4_pino.identification.data import DEFAULT_CUTOFF
    from par4_pino.identification.friction import DEFAULT_FRICTION_VELOCITY

    p.add_argument(
        "data",
        nargs="?",
        metavar="DATA.csv",
        help="measured motion: header t,theta1..theta4,tau1..tau4 [s, rad, N m], uniform",
    )
    p.add_argument("--validate", metavar="VALID.csv", help="data to validate the result on")
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output directory (written whole at the end; an earlier identification there "
        "is replaced)",
    )
    p.add_argument(
        "--cutoff",
        type=finite_float,
        default=DEFAULT_CUTOFF,
        help="cut-off of the zero-phase Butterworth filter on theta [Hz]",
    )
    p.add_argument(
        "--constrained",
        action="store_true",
        help="report the nearest physically consistent estimate instead of the least squares",
    )
    p.add_argument(
        "--no-friction",
        action="store_true",
        help="fit the rigid body only (default: also Coulomb and viscous friction per joint)",
    )
    p.add_argument(
        "--friction-velocity",
        type=finite_float,
        default=DEFAULT_FRICTION_VELOCITY,
        metavar="VS",
        help="width of the smooth Coulomb law Fc tanh(dtheta/VS) [rad/s]; 0: sign(dtheta)",
    )
    p.add_argument(
        "--accept-poor-fit",
        action="store_true",
        help="keep a fit that does not explain its data (residual far above the noise, not "
        "physically consistent, or ill-conditioned) instead of failing",
    )
    g = p.add_argument_group("simulated data (--simulate: on the complete plant, instead of DATA)")
    g.add_argument("--simulate", action="store_true", help="simulate DATA and VALID.csv")
    for flag, kind, metavar, text in (
        ("--noise", finite_float, "SIGMA", "torque noise [N m] (0.02)"),
        ("--theta-noise", finite_float, "RAD", "angle noise (0)"),
        (
            "--encoder-bits",
            int,
            "B",
            f"encoder resolution, {MIN_ENCODER_BITS}-52 bits per turn, 0: exact angles (18)",
        ),
        ("--seed", int, None, "noise seed (0)"),
        (
            "--excitation",
            None,
            "FILE",
            "the motion of 'par4 excite': its FILE.json, or its FILE.csv with the JSON "
            "beside it (default: designed now)",
        ),
        ("--periods", int, None, "periods simulated (5: 10 s at T = 2 s)"),
        (
            "--true-robot",
            None,
            "FILE",
            "parameter file of the robot simulated (default --robot): identify a robot "
            "that differs from the nominal one",
        ),
        (
            "--true-coulomb",
            finite_float,
            "FC",
            "Coulomb friction of the simulated plant's joints [N m] (0)",
        ),
        (
            "--true-viscous",
            finite_float,
            "FV",
            "viscous friction of the simulated plant's joints [N m s/rad] (0)",
        ),
    ):
        g.add_argument(flag, type=kind, metavar=metavar, help=text)
    _design_arguments(p)
    add_json(p)


#: Fewest encoder bits accepted (below, a step of more than 1.4 degrees is no encoder).
MIN_ENCODER_BITS = 8

_SIMULATE_OPTIONS = {
    "noise": 0.02,
    "theta_noise": 0.0,
    "encoder_bits": 18,
    "seed": 0,
    "periods": 5,
    "excitation": None,
    "true_robot": None,
    "true_coulomb": 0.0,
    "true_viscous": 0.0,
}


def _check_identify_arguments(args: argparse.Namespace) -> None:
    """Every command-line value that needs no data, checked before any work (exit 2)."""
    given = [k for k in _SIMULATE_OPTIONS if getattr(args, k) is not None]
    if args.simulate and args.data:
        raise UsageError("DATA and --simulate exclude each other")
    if not args.simulate and not args.data:
        raise UsageError("give DATA.csv, or --simulate")
    if not args.simulate and given:
        opts = ", ".join("--" + k.replace("_", "-") for k in given)
        raise UsageError(f"{opts} apply to --simulate only")
    design = sorted(set(getattr(args, "design_options", ())))
    if args.excitation is not None and design:
        raise UsageError(
            f"{', '.join(design)} {'designs' if len(design) == 1 else 'design'} the motion, "
            "and --excitation gives it: use one or the other"
        )
    if not args.cutoff > 0:
        raise UsageError(f"--cutoff must be a positive frequency [Hz], got {args.cutoff:g}")
    if not args.friction_velocity >= 0:
        raise UsageError(
            f"--friction-velocity must be non-negative [rad/s], got {args.friction_velocity:g}"
        )
    if args.no_friction and args.friction_velocity != _default(args, "friction_velocity"):
        raise UsageError("--friction-velocity applies to the friction fit, not --no-friction")
    bits = args.encoder_bits
    if bits is not None and bits != 0 and not MIN_ENCODER_BITS <= bits <= 52:
        raise UsageError(
            f"--encoder-bits must be 0 (exact angles) or {MIN_ENCODER_BITS} to 52 bits, got {bits}"
        )
    for name in ("noise", "theta_noise", "true_coulomb", "true_viscous"):
        v = getattr(args, name)
        if v is not None and v < 0:
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"{flag} must be non-negative, got {v:g}")
    if args.periods is not None and args.periods < 1:
        raise UsageError("--periods must be at least 1")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    if args.simulate:  # the simulated data's sample time is 1 ms
        from par4_pino.identification.data import check_cutoff

        with usage_errors():
            check_cutoff("--cutoff", args.cutoff, 1e-3)


def _default(args: argparse.Namespace, name: str) -> Any:
    from par4_pino.identification.friction import DEFAULT_FRICTION_VELOCITY

    return {"friction_velocity": DEFAULT_FRICTION_VELOCITY}[name]


def _check_data(data, robot, cutoff: float) -> None:
    """Data checks that need no fit (exit 1): the cut-off against its sampling, the angles
    against the robot's reach (every 50th sample)."""
    from par4_pino.errors import ForwardKinematicsError
    from par4_pino.identification import DataError
    from par4_pino.identification.data import check_arm_angles, check_cutoff

    check_cutoff(data.source, cutoff, data.dt)
    check_arm_angles(data.source, data.t, data.theta)
    try:
        robot.forward_kinematics(data.theta[::50])
    except ForwardKinematicsError as exc:
        raise DataError(
            data.source,
            f"the joint angles are not poses of robot {robot.params.name!r} ({exc}); are they "
            "in radians?",
        ) from None


def _staging(out: Path) -> Path:
    """The temporary sibling an identification is written to (renamed to ``out`` at the
    end); refuses an ``out`` that is not a directory or holds something else."""
    from par4_pino.errors import OutputError

    if out.exists():
        if not out.is_dir():
            raise OutputError(out, "exists and is not a directory")
        kept = {p.name for p in out.iterdir()} - set(_OUTPUTS)
        if kept:
            raise OutputError(
                out,
                f"holds files that are no identification's ({', '.join(sorted(kept)[:3])}); "
                "choose another directory",
            )
    if not out.parent.is_dir():
        raise OutputError(out, f"directory {out.parent} does not exist")
    import tempfile

    try:
        return Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    except OSError as exc:
        raise OutputError(out, exc.strerror or str(exc)) from None


def _publish(stage: Path, out: Path) -> None:
    """Move the finished ``stage`` to ``out``, replacing an earlier identification."""
    import os
    import shutil

    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(stage, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


#: The files an identification directory holds.
_OUTPUTS = ("identification.json", "simulation.json", "data.csv", "validation.csv")


@command("identify", _identify_arguments)
def identify_command(args: argparse.Namespace, ctx: Context) -> int:
    """Identify the robot's base parameters and joint friction from motion data (or
    simulated data).

    Estimates theta, dtheta, ddtheta from DATA.csv (zero-phase Butterworth filter at
    --cutoff, central differences), fits the 49 base parameters of the closed-chain regressor
    and the Coulomb and viscous friction of each joint (unless --no-friction) by weighted
    least squares (per-joint weights from a first pass), with standard deviations, the
    regressor's condition number and a physical-consistency check. A fit that does not
    explain its data fails (exit 1, nothing written) unless --accept-poor-fit: a residual
    above 5x the torque noise estimated from the data, a physically inconsistent estimate
    (chi-square test), or a condition number above 1e4 (unit columns); data that excite no
    parameters (the robot at rest, a singular regressor) are refused. Writes
    DIR/identification.json: the base parameters (named by the physical bodies) and the
    friction coefficients [N m, N m s/rad] with their sigma and covariance, the condition
    number, the residual RMS per joint, the fit's quality and, with --validate, the
    per-joint torque RMS of the identified and of the nominal simplified model on VALID.csv.
    The identified model (friction included) is then usable as 'par4 feedforward --model
    DIR/identification.json'.

    With --simulate, DATA is recorded on the complete plant (TFPD with the simplified
    feedforward tracking the exciting trajectory, sensor noise added, the plant's joint
    friction --true-coulomb, --true-viscous) and written to DIR/data.csv, and VALID.csv is
    the pick-and-place cycle recorded the same way (DIR/validation.csv); the validation then
    also compares the models' torques with the plant's own along the noise-free cycle
    (model_error).
    """
    from par4_pino.identification import FrictionModel, identify, read_motion, validate

    _check_identify_arguments(args)
    robot = ctx.robot
    data = None if args.simulate else read_motion(args.data)  # bad input fails before DIR
    valid = read_motion(args.validate, field="--validate") if args.validate else None
    for d in (data, valid):
        if d is not None:
            _check_data(d, robot, args.cutoff)
    out = Path(args.out).expanduser()
    friction = None if args.no_friction else FrictionModel(4, args.friction_velocity)
    with output_lock(out):
        stage = _staging(out)
        try:
            extra: dict[str, Any] = {}
            if args.simulate:
                data, sim_valid, extra = _simulate(args, ctx, out, stage)
                valid = valid if valid is not None else sim_valid
            ctx.note(f"identifying from {len(data)} samples of {data.source}")
            ident = identify(
                data, robot, cutoff=args.cutoff, constrained=args.constrained, friction=friction
            )
            if not args.accept_poor_fit:
                ident.quality.require("--accept-poor-fit keeps it")
            model = ident.model(_dynamics(robot))
            if valid is not None:
                v = validate(model, valid, robot, cutoff=args.cutoff)
                if "model_error" in extra:
                    v["model_error"] = _model_error(model, robot, extra.pop("model_error"))
                ident = ident.with_validation(v)
            ident.save(stage / "identification.json")
            if extra:
                atomic_write_text(
                    stage / "simulation.json", json.dumps(to_plain(extra), indent=2) + "\n"
                )
            _publish(stage, out)
        finally:
            if stage.exists():
                import shutil

                shutil.rmtree(stage, ignore_errors=True)
    ctx.note(f"wrote {out / 'identification.json'}")
    result = ident.to_dict()
    return emit(ctx, args.json, result, lambda: _summary(ident))


def _dynamics(robot):
    from par4_pino.identification import dynamics_of

    return dynamics_of(robot)


def _excitation_spec(path: str):
    """The Fourier motion of ``par4 excite``: its JSON, or its CSV with the JSON beside it."""
    from par4_pino.errors import ParameterError
    from par4_pino.identification import FourierExcitation

    src = Path(path)
    if src.suffix.lower() == ".csv":
        sidecar = src.with_suffix(".json")
        if not sidecar.is_file():
            raise ParameterError(
                "excitation",
                f"{src} is a sampled motion; its Fourier coefficients are read from {sidecar} "
                "('par4 excite' writes it beside the CSV), which does not exist",
                str(src),
            )
        src = sidecar
    doc = parse_text_input(src, json.loads, kind="JSON", field="excitation")
    try:
        return FourierExcitation.from_dict(doc.get("excitation", doc))
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise ParameterError("excitation", f"not an excitation: {exc}", str(src)) from None


def _simulate(args, ctx: Context, out: Path, stage: Path):
    """DATA and VALID recorded on the complete plant (see ``identify``'s help), written to
    ``stage`` (labelled with their final place in ``out``)."""
    from par4_pino.identification import (
        MeasurementNoise,
        excitation_trajectory,
        simulate_measurements,
    )
    from par4_pino.robot import Robot
    from par4_pino.simulation import PlantVariation

    opts = {
        k: (getattr(args, k) if getattr(args, k) is not None else v)
        for k, v in _SIMULATE_OPTIONS.items()
    }
    with usage_errors():
        noise = MeasurementNoise(
            tau=opts["noise"], theta=opts["theta_noise"], encoder_bits=opts["encoder_bits"]
        )
    truth = Robot.from_file(opts["true_robot"]) if opts["true_robot"] else ctx.robot
    variation = None
    if opts["true_coulomb"] or opts["true_viscous"]:
        variation = PlantVariation(coulomb=opts["true_coulomb"], viscous=opts["true_viscous"])
    if opts["excitation"]:
        spec = _excitation_spec(opts["excitation"])
        design = None
    else:
        args.periods = opts["periods"]
        design = _design(ctx, args)
        spec = design.spec
    fine = replace(spec, dt=CONTROL_PERIOD, periods=opts["periods"])
    encoder = (
        f"{noise.encoder_bits}-bit encoder" if noise.encoder_bits else "exact angles (no encoder)"
    )
    friction = (
        f", joint friction {opts['true_coulomb']:g} N m + {opts['true_viscous']:g} N m s/rad"
        if variation is not None
        else ""
    )
    ctx.note(
        f"simulating {fine.duration:g} s on the complete plant (TFPD, simplified feedforward, "
        f"torque noise {noise.tau:g} N m, {encoder}{friction})"
    )
    meas = simulate_measurements(
        truth,
        excitation_trajectory(truth, fine),
        noise=noise,
        seed=opts["seed"],
        source=str(out / "data.csv"),
        variation=variation,
    )
    cycle = truth.trajectory()
    vmeas = simulate_measurements(
        truth,
        cycle,
        noise=noise,
        seed=opts["seed"] + 1,
        source=str(out / "validation.csv"),
        variation=variation,
    )
    meas.data.write(stage / "data.csv")
    vmeas.data.write(stage / "validation.csv")
    extra = {
        "data": meas.settings,
        "validation": vmeas.settings,
        "excitation": spec.to_dict() if design is None else design.to_dict(),
        "true_robot": truth.params.to_dict(),
        "model_error": (truth, cycle, variation),
    }
    return meas.data, vmeas.data, extra


def _model_error(model, robot, truth_and_cycle) -> dict[str, Any]:
    """The models' torques against the plant's own along the noise-free cycle."""
    from par4_pino.simulation.variations import friction

    truth, cycle, variation = truth_and_cycle
    args = (cycle.theta, cycle.dtheta, cycle.ddtheta)
    tau = truth.model("complete").inverse_dynamics(*args, chi=cycle.chi)
    if variation is not None:
        tau = tau + friction(
            cycle.dtheta,
            np.asarray(variation.coulomb),
            np.asarray(variation.viscous),
            variation.friction_velocity,
        )
    rms = {
        name: np.sqrt(
            np.mean((tau - robot.model(m).inverse_dynamics(*args, chi=cycle.chi)) ** 2, axis=0)
        )
        for name, m in (("rms_identified", model), ("rms_simplified", "simplified"))
    }
    return {
        "reference": "the complete plant's inverse dynamics (and joint friction) along the "
        "noise-free cycle",
        **{k: v.tolist() for k, v in rms.items()},
        "ratio": (rms["rms_simplified"] / rms["rms_identified"]).tolist(),
        "units": "N m",
    }


def _summary(ident):
    p = ident.physical
    fr = ident.friction
    what = f"{ident.base.rank} base parameters" + (
        f" and {fr.size} friction coefficients ({fr.law})" if fr is not None else ""
    )
    src = ident.data.get("source")
    yield f"{what} from {ident.samples} samples of {src} ({ident.seconds:.2f} s)"
    yield f"condition number {ident.cond:.4g} (unit columns: {ident.cond_scaled:.4g})"
    yield f"residual RMS [N m]     {fmt_vec(ident.residual_rms, '9.4g')}"
    q = ident.quality
    if q is not None:
        yield f"torque noise [N m]     {fmt_vec(q.noise_level, '9.4g')} (estimated from the data)"
        verdict = "explains its data" if q.ok else "POOR FIT (kept: --accept-poor-fit)"
        yield f"fit: {verdict}" + "".join(f"; {r}" for r in q.reasons)
    if p is not None:
        verdict = "yes" if p.consistent else "not shown"
        yield (
            f"physically consistent: {verdict} (chi2 {p.chi2:.4g} vs {p.chi2_limit:.4g}; "
            f"{sum(c.ok for c in p.sign_checks)} of {len(p.sign_checks)} positive "
            "combinations above -3 sigma)"
        )
    if fr is not None:
        n = fr.n_joints
        yield "joint friction, value ± sigma:"
        for j in range(n):
            yield (
                f"  joint {j + 1}: Coulomb {ident.coulomb[j]:+.4f} ± "
                f"{ident.friction_sigma[j]:.4f} N m, viscous {ident.viscous[j]:+.4f} ± "
                f"{ident.friction_sigma[n + j]:.4f} N m s/rad"
            )
    v = ident.validation
    if v is not None:
        yield f"validation on {v['source']} ({v['samples']} samples), torque RMS [N m]:"
        yield f"  identified           {fmt_vec(v['rms_identified'], '9.4g')}"
        if "prediction_std_rms" in v:
            yield f"    its prediction std {fmt_vec(v['prediction_std_rms'], '9.4g')}"
        yield f"  simplified           {fmt_vec(v['rms_simplified'], '9.4g')}"
        if "coverage" in v:
            c = v["coverage"]
            yield (
                f"  {100 * c['fraction_inside']:.1f} % of its samples within the identified "
                "data's ranges of theta, |dtheta| and phi"
            )
        if "model_error" in v:
            me = v["model_error"]
            yield "against the plant along the noise-free cycle [N m]:"
            yield f"  identified           {fmt_vec(me['rms_identified'], '9.4g')}"
            yield f"  simplified           {fmt_vec(me['rms_simplified'], '9.4g')}"
    from par4_pino.identification.fit import base_units

    yield "base parameter (independent one; * absorbs others: see the JSON) value ± sigma"
    units = base_units(ident.base)
    for sym, u, b, s, n in zip(ident.base.symbols, units, ident.beta, ident.sigma, ident.nominal):
        yield f"  {sym:<22} {b:+.5e} ± {s:.2e} {u:<6} (nominal {n:+.5e})"
