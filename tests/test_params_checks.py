"""Parameter Modules: declared domains drive checks (eager and traced), unit-mistake
warnings, repr/summary, preset overrides, calibration kinds and argument types."""

from __future__ import annotations

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax import MuscleParams, StringParams, TendonParams
from tendax.calibrate import field_kind
from tendax.mtu import MTUParams
from tendax.tendon import WormLikeChainCollagen

PRESETS = {
    "string.human_tendon": StringParams.human_tendon,
    "tendon.cat_soleus": TendonParams.cat_soleus,
    "tendon.human_patellar": TendonParams.human_patellar,
    "tendon.slides_tendon": TendonParams.slides_tendon,
    "muscle.cat_soleus": MuscleParams.cat_soleus,
    "mtu.cat_soleus": MTUParams.cat_soleus,
    "collagen.wlc": WormLikeChainCollagen,
}

# (class, field) for every declared field of the flat parameter classes.
FIELDS = [
    (cls, f.name)
    for cls in (StringParams, TendonParams, MuscleParams, WormLikeChainCollagen)
    for f in dataclasses.fields(cls)
    if "domain" in f.metadata
]


def _bad_value(cls, name):
    """A value outside the declared domain of `cls.name`."""
    domain = {f.name: f.metadata for f in dataclasses.fields(cls)}[name]["domain"]
    return {"positive": -1.0, "nonnegative": -1.0, "negative": 1.0, "fraction": 1.5,
            "open_fraction": 1.0, "real": np.inf}[domain]


@pytest.mark.parametrize("preset", PRESETS.values(), ids=PRESETS.keys())
def test_preset_is_valid_and_repr_shows_every_value(preset):
    params = preset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a preset must not trigger a unit warning
        assert params.check() is params
    text = repr(params)
    for f in dataclasses.fields(params):
        assert f"{f.name}=" in text
    summary = params.summary()
    assert type(params).__name__ in summary


def test_repr_has_values_and_units():
    text = repr(StringParams.human_tendon())
    assert "E=2e+07 Pa" in text and "d_T=0.003 m" in text and "eta=2e+08 N s/m^2" in text
    assert "typical [100000, 5e+09]" in StringParams().summary()


@pytest.mark.parametrize(
    "preset, field, value",
    [(StringParams.human_tendon, "E", 25e6), (TendonParams.cat_soleus, "r_a", 0.05),
     (TendonParams.human_patellar, "E_hat", 2e9), (TendonParams.slides_tendon, "V_f", 0.6),
     (MuscleParams.cat_soleus, "F_max", 40.0)],
)
def test_presets_accept_overrides(preset, field, value):
    assert getattr(preset(**{field: value}), field) == value


@pytest.mark.parametrize("cls, name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_out_of_domain_field_raises_naming_it(cls, name):
    bad = _bad_value(cls, name)
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} must be"):
        cls(**{name: bad}).check()
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} must be"):
        cls(**{name: np.nan}).check()


@pytest.mark.parametrize("cls, name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_out_of_domain_field_raises_under_jit(cls, name):
    base = cls()

    @jax.jit
    def use(value):
        p = eqx.tree_at(lambda q: getattr(q, name), base, value).check()
        return jnp.asarray(getattr(p, name)) * 2.0

    good = float(getattr(base, name))
    assert float(use(good)) == pytest.approx(2 * good)
    with pytest.raises(Exception, match=rf"{cls.__name__}\.{name} must be"):
        jax.block_until_ready(use(_bad_value(cls, name)))
    with pytest.raises(Exception, match=rf"{cls.__name__}\.{name} must be"):
        jax.block_until_ready(use(jnp.nan))


def test_checks_hold_under_vmap_and_grad():
    P = StringParams()

    def alpha(E):
        return eqx.tree_at(lambda p: p.E, P, E).check().alpha

    np.testing.assert_allclose(jax.vmap(alpha)(jnp.array([1e7, 2e7])),
                               [alpha(1e7), alpha(2e7)], rtol=1e-14)
    with pytest.raises(Exception, match="StringParams.E must be"):
        jax.block_until_ready(jax.vmap(alpha)(jnp.array([1e7, -2e7])))
    assert float(jax.grad(alpha)(2e7)) == pytest.approx(float(alpha(2e7)) / 2e7, rel=1e-12)
    with pytest.raises(Exception, match="StringParams.E must be"):
        jax.block_until_ready(jax.grad(alpha)(-2e7))


@pytest.mark.parametrize(
    "make, field",
    [(lambda: StringParams(E=20.0), "StringParams.E"),          # 20 "MPa"
     (lambda: TendonParams(r_f=4.0), "TendonParams.r_f"),       # 4 "µm"
     (lambda: MuscleParams(l_opt=40.8), "MuscleParams.l_opt")],  # 40.8 "mm"
)
def test_unit_mistakes_warn_with_unit_and_range(make, field):
    with pytest.warns(tendax.UnitWarning, match=rf"{field} = .* typical range .* \(m|Pa\)"):
        make().check()


def test_strain_in_percent_warns_and_below_minus_one_raises():
    T = TendonParams()
    with pytest.warns(tendax.UnitWarning, match="fractions"):
        tendax.tendon.stress_strain(T, [5.0])           # 5 "%"
    with pytest.raises(ValueError, match="must be > -1"):
        tendax.tendon.stress_strain(T, [-2.0])


def test_calibration_kinds_follow_declared_domains():
    assert field_kind(StringParams(), "E") == "positive"
    assert field_kind(StringParams(), "Z") == "real"
    assert field_kind(TendonParams(), "V_f") == "fraction"
    assert field_kind(MTUParams.cat_soleus(), "muscle.v_m") == "negative"
    assert field_kind(MTUParams.cat_soleus(), "tendon.eta_t") == "positive"
    with pytest.raises(AttributeError, match="field_kind"):
        tendax.calibrate.DEFAULT_KINDS  # noqa: B018


def test_wrong_argument_types_are_type_errors():
    M, T = MuscleParams(), TendonParams()
    with pytest.raises(TypeError, match="MTUParams.muscle must be a MuscleParams, got "
                                        "TendonParams"):
        MTUParams(T, M)
    with pytest.raises(TypeError, match="params must be a TendonParams, got dict"):
        tendax.tendon.stress_strain({"r_a": 0.075}, [0.01])
    with pytest.raises(TypeError, match="params must be a TendonParams, got StringParams"):
        tendax.tendon.force(StringParams(), [0.056])


def test_incompatible_batch_shapes_name_the_fields():
    from tendax._internal._batching import batch_shape

    assert batch_shape(StringParams(E=jnp.array([1e7, 2e7]))) == (2,)
    assert batch_shape(StringParams(E=[1e7, 2e7, 3e7])) == (3,)
    with pytest.raises(ValueError, match=r"E: \(2,\), eta: \(3,\)"):
        batch_shape(StringParams(E=jnp.array([1e7, 2e7]), eta=jnp.ones(3) * 1e8))


@pytest.mark.parametrize("model", ["tendon", "string", "mtu"])
def test_preset_names_are_the_classes_presets(model):
    """The command line's preset choices (one jax-free list) are exactly classmethods of
    each model's parameters (or `"default"`, the class's defaults) that build a valid
    instance."""
    from tendax._internal._presets import PRESETS
    from tendax.mtu import MTUParams
    from tendax.string import StringParams
    from tendax.tendon import TendonParams

    cls = {"tendon": TendonParams, "string": StringParams, "mtu": MTUParams}[model]
    for name in PRESETS[model]:
        made = cls() if name == "default" else getattr(cls, name)()
        assert isinstance(made.check(), cls)
