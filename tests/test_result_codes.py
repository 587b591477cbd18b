"""Every result type carries a diffrax `result`, so a `throw=False` caller (or one under
its own jit) can tell why a value is NaN (issue 25)."""

import dataclasses
import importlib
import math

import diffrax
import equinox as eqx
import jax.numpy as jnp
import pytest

import tendax  # noqa: F401  (float64)
from tendax.dynamics import LyapunovSpectrum, PhasePortrait, PoincareSection, poincare_section
from tendax.mtu import ContractionResult
from tendax.string import StringSolution, SweepResult
from tendax.tendon import DamageCurve, DamageCycle, ForceCycle, LoadCycle, StressStrain

RESULT_TYPES = (ContractionResult, StringSolution, SweepResult, StressStrain, ForceCycle,
                DamageCurve, DamageCycle, LoadCycle, LyapunovSpectrum, PoincareSection,
                PhasePortrait)
PUBLIC = ("tendax", "tendax.string", "tendax.tendon", "tendax.dynamics", "tendax.mtu",
          "tendax.muscle", "tendax.solvers", "tendax.calibrate")


@pytest.mark.parametrize("cls", RESULT_TYPES, ids=lambda c: c.__name__)
def test_result_type_has_result(cls):
    fields = {f.name for f in dataclasses.fields(cls)}
    assert "result" in fields, f"{cls.__name__} has no .result"


def test_every_public_result_type_is_listed():
    # A public Module of save times, strains or step counts is a solve's result: it is
    # in RESULT_TYPES (so the test above covers it).
    found = set()
    for name in PUBLIC:
        mod = importlib.import_module(name)
        for attr in dir(mod):
            c = getattr(mod, attr)
            if (isinstance(c, type) and issubclass(c, eqx.Module)
                    and {f.name for f in dataclasses.fields(c)} & {"ts", "eps", "num_steps"}):
                found.add(c)
    assert found <= set(RESULT_TYPES), sorted(c.__name__ for c in found - set(RESULT_TYPES))


def test_poincare_section_reports_its_result():
    def field(t, y, args):
        return jnp.array([y[1], -y[0] - 0.5 * y[1] + jnp.cos(t)])

    section, portrait = poincare_section(field, jnp.zeros(2), None, period=2 * math.pi,
                                         n_periods=2, samples_per_period=4)
    for out in (section, portrait):
        assert bool(out.result == diffrax.RESULTS.successful)
