"""The compiled plants' one step (simulation/plants.py, simulation/variations.py): the varied
plant is the compiled plant with the variation as an extra input. Oracle: a fake step that
records its inputs and returns a chosen drift, so no C is compiled."""

from __future__ import annotations

import numpy as np
import pytest

from par4_pino.errors import DriftError
from par4_pino.simulation import plants, variations


class _Library:
    """A stand-in for a FunctionLibrary: its step returns (θ+1, θ̇+2, χ+3, drift)."""

    def __init__(self, drift: float) -> None:
        self.drift, self.calls = drift, []

    def evaluator(self, name: str):
        def step(chi, theta, dtheta, tau, h, *extra):
            self.calls.append((name, len(extra), *(np.copy(e) for e in extra)))
            return theta + 1.0, dtheta + 2.0, chi + 3.0, self.drift

        return step


def _plants(drift: float, monkeypatch):
    lib = _Library(drift)
    monkeypatch.setattr(variations, "varied_library", lambda robot, plant: lib)
    x0 = (np.zeros(4), np.zeros(4), np.zeros(4))
    compiled = plants.CompiledPlant(lib, *x0, name="simplified")
    varied = variations.VariedPlant(None, "complete", [0.5, 2.0], *x0)
    return lib, compiled, varied


def test_step_and_advance_pass_the_variation_and_update_the_state(monkeypatch):
    lib, compiled, varied = _plants(0.0, monkeypatch)
    for p in (compiled, varied):
        p.step(np.ones(4), 1e-3)
        assert p.advance(np.ones(4), 1e-3) == 0.0
        np.testing.assert_array_equal(p.theta, 2.0)
        np.testing.assert_array_equal(p.dtheta, 4.0)
        np.testing.assert_array_equal(p.chi, 6.0)
        assert p.t == pytest.approx(2e-3)
    assert [c[:2] for c in lib.calls] == [("plant_step", 0)] * 2 + [("varied_plant_step", 1)] * 2
    np.testing.assert_array_equal(lib.calls[-1][2], [0.5, 2.0])


def test_drift_error_names_the_plant(monkeypatch):
    _, compiled, varied = _plants(1.0, monkeypatch)
    with pytest.raises(DriftError, match="forward kinematics of the simplified plant"):
        compiled.step(np.ones(4), 1e-3)
    with pytest.raises(DriftError, match="forward kinematics of the varied complete plant"):
        varied.step(np.ones(4), 1e-3)
    assert compiled.t == 0.0 and varied.t == 0.0  # a refused step leaves the state
    assert varied.advance(np.ones(4), 1e-3) == 1.0  # advance reports, the loop decides
