"""A closed loop that diverges stops with one plain error; figures that do not exist are None.

Oracles: both engines run the same period definition, so they stop at the same sample with
the same message; the error's bound is the documented one and the error past it is the
recorded |e| (an independent evaluation of θ − θ_d at that time); the combined errors are
still the plant errors they replace (``except AssemblyModeError`` / ``DriftError`` hold).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from par4_pino import simulate
from par4_pino.errors import (
    AssemblyModeError,
    DriftError,
    InterferenceError,
    ParameterError,
    UnstableLoopError,
)
from par4_pino.simulation import DIVERGENCE_BOUND, ClosedLoop, SimulationSettings


def _both(loop):
    errors = []
    for engine in ("reference", "compiled"):
        with pytest.raises(UnstableLoopError) as info:
            loop.run(engine)
        errors.append(info.value)
    assert str(errors[0]) == str(errors[1]) and "\n" not in str(errors[0])
    assert "drift" not in str(errors[0]) and "assembly mode" not in str(errors[0])
    return errors[0]


def test_undamped_loop_is_unstable_and_still_an_interference_error(robot):
    """From the coordinates start (a 3.5-turn screw motion) the undamped loop grows past its
    initial error as the sub-platforms meet: both errors at once. From the physical start
    (the default) it oscillates near e(0) until they meet, later: an interference error."""
    coordinates = SimulationSettings(initial_error_convention="coordinates")
    err = _both(ClosedLoop("tffpd", robot=robot, kd=0.0, settings=coordinates))
    assert isinstance(err, InterferenceError) and err.mode == "sub-platforms too close"
    assert err.time == pytest.approx(0.0313) and err.inputs["kd"] == [0.0] * 4
    assert err.error > err.bound == pytest.approx(0.2)
    back = pickle.loads(pickle.dumps(err))  # crosses process boundaries with its evidence
    assert type(back) is type(err) and back.mode == err.mode and str(back) == str(err)
    physical = []  # the sub-platforms meet before |e| passes e(0): the same sample on both
    for engine in ("reference", "compiled"):
        with pytest.raises(InterferenceError, match="sub-platforms too close") as info:
            ClosedLoop("tffpd", robot=robot, kd=0.0).run(engine)
        physical.append(info.value)
    assert not any(isinstance(e, UnstableLoopError) for e in physical)
    assert str(physical[0]) == str(physical[1]) and physical[0].time == pytest.approx(0.3154)


def test_huge_uncertainty_loses_the_pose_at_once(robot):
    err = _both(ClosedLoop("tffpd", robot=robot, settings=SimulationSettings(uncertainty=1e6)))
    assert isinstance(err, DriftError) and err.time == pytest.approx(1e-4)
    assert "uncertainty a [N m] = 1e+06" in str(err)


def test_no_torque_lets_the_error_grow_past_the_bound(robot):
    loop = ClosedLoop("tffpd", robot=robot, settings=SimulationSettings(torque_limit=1e-12))
    err = _both(loop)
    assert not isinstance(err, AssemblyModeError | DriftError)
    assert err.bound == DIVERGENCE_BOUND and err.error > DIVERGENCE_BOUND
    # the sample before it is still within the bound: the first one past it, not a later one
    k = int(round(err.time / loop.dt))
    short = loop.trajectory.t[k - 1]
    run = simulate("tffpd", robot=robot, settings=loop.settings, trajectory=_cut(loop, k))
    assert run.t[-1] == pytest.approx(short)
    assert np.max(np.abs(run.error[-1])) <= DIVERGENCE_BOUND


def _cut(loop, k):
    from par4_pino.trajectory import Trajectory

    tr = loop.trajectory
    fields = ("chi", "dchi", "ddchi", "jerk", "theta", "dtheta", "ddtheta")
    return Trajectory(t=tr.t[:k], spec=None, **{f: getattr(tr, f)[:k] for f in fields})


def test_figures_that_do_not_exist(robot):
    r = simulate("tffpd", robot=robot, engine="compiled", kd=1e308)
    m = r.metrics()
    assert m.controller_us_per_step is None and m.to_dict()["controller_us_per_step"] is None
    assert np.all(np.isnan(m.convergence_time))
    assert m.to_dict()["convergence_time"] == [None] * 4
    np.testing.assert_allclose(m.saturation_time, 0.5, rtol=1e-12)  # 5000 periods, not 5001
    timed = simulate("tffpd", robot=robot, engine="reference")  # the engine that times it
    assert timed.metrics().controller_us_per_step > 0
    with pytest.raises(ParameterError, match="uncertainty"):
        SimulationSettings(uncertainty=-2.0)
