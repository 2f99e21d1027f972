"""One registry type: names → entries, decorator registration, case-insensitive lookup, and
unknown names refused with a Par4Error that is a ValueError and lists the choices."""

from __future__ import annotations

import pytest

from par4_pino._registry import Registry
from par4_pino.errors import Par4Error, UnknownNameError


def test_register_lookup_and_refusal():
    reg: Registry[type] = Registry("widget")

    @reg.register("spoke")
    class Spoke:
        pass

    @reg.register
    class Hub:
        name = "hub"

    assert reg["Spoke"] is Spoke and reg.get("hub") is Hub and list(reg) == ["spoke", "hub"]
    assert "HUB" in reg and "rim" not in reg and len(reg) == 2
    assert reg.register("spoke", Spoke) is Spoke  # the same object again: a no-op
    with pytest.raises(ValueError, match="registered already"):
        reg.register("spoke", Hub)
    with pytest.raises(ValueError, match="lower-case identifier"):
        reg.register("Bad Name", Hub)
    with pytest.raises(UnknownNameError, match=r"unknown widget 'rim'; choose one of spoke, hub"):
        reg["rim"]
    assert reg.get("rim", None) is None
    reg.unregister("spoke")
    assert list(reg) == ["hub"]


def _registries():
    from par4_pino.analysis.studies import STUDIES, make_study
    from par4_pino.control import CONTROLLERS, make_controller
    from par4_pino.models import MODELS, check_model
    from par4_pino.simulation import ENGINES, PLANTS, ClosedLoop, check_plant

    return [
        ("model", MODELS, check_model),
        ("plant", PLANTS, check_plant),
        ("controller", CONTROLLERS, make_controller),
        ("engine", ENGINES, lambda n: ClosedLoop("tfpd").engine(n)),
        ("study", STUDIES, make_study),
    ]


@pytest.mark.parametrize("what", ["model", "plant", "controller", "engine", "study"])
def test_every_registry_refuses_unknown_names_listing_them(what):
    _, reg, use = next(r for r in _registries() if r[0] == what)
    assert isinstance(reg, Registry)
    with pytest.raises(UnknownNameError) as err:
        use("nonesuch")
    assert isinstance(err.value, Par4Error) and isinstance(err.value, ValueError)
    assert str(err.value) == f"unknown {what} 'nonesuch'; choose one of {', '.join(reg)}"


def test_backends_are_a_registry_too():
    from par4_pino.optimisation import BACKEND_NAMES, OptimisationInputError, make_backend
    from par4_pino.optimisation.backends import BACKENDS

    assert BACKEND_NAMES == BACKENDS.names() == ("serial", "batched", "process", "dask")
    with pytest.raises(OptimisationInputError, match="allowed: serial, batched, process, dask"):
        make_backend("nonesuch")
    assert make_backend("serial").name == "serial"


def test_the_studies_read_the_controllers_of_the_comparison():
    from par4_pino.analysis import comparison
    from par4_pino.analysis.studies import _common, robustness

    assert not hasattr(_common, "CONTROLLERS")  # no shadow of par4_pino.control.CONTROLLERS
    assert robustness.CONTROLLER_SET is comparison.CONTROLLER_SET
