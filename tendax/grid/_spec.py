"""What a grid runs: a model's core solve, its parameters and what to keep per member.

A `GridModel` names one model for `tendax.grid.run_grid`: the base parameter Module,
the model arguments that may also be axes (the string model's forcing frequency),
a `member` function (one member's core solve and its reduction to a few numbers,
jittable and unbatched) and the `Output`s it returns. `string_model`, `tendon_model`
and `mtu_model` build the three shipped ones; any other model is a `GridModel` with
its own `member` function (a module-level function, so that dask can pickle it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._internal._batching import floats_as_arrays
from .._internal._errors import CODE_SUCCESS, result_code
from .._internal._params import field_spec, get_field, set_fields
from .._internal._validate import (
    check_choice,
    check_count,
    check_finite,
    check_positive,
    reject_renamed,
)


@dataclasses.dataclass(frozen=True)
class Output:
    """One quantity kept per member: its per-member shape, dtype, unit and dims."""

    name: str
    shape: tuple = ()
    dtype: str = "float64"
    unit: str = "-"
    dims: tuple = ()
    """Names of the per-member dimensions (one per entry of `shape`)."""
    coords: tuple = ()
    """Optional `(dim, values)` pairs for those dimensions (e.g. the strains)."""
    coord_units: tuple = ()
    """`(dim, unit)` pairs: the unit of a coordinate of `coords` (e.g. `("strain", "-")`),
    or, for a dimension whose entries differ in unit (the states of a Poincaré point),
    `(dim, (unit, ...))` with one unit per entry (the view's `<dim>_units` coordinate)."""
    description: str = ""

    @property
    def fill(self):
        """Value of a member not run yet: NaN, -1 for `result`, 0 for other ints."""
        if self.dtype.startswith("float"):
            return float("nan")
        return -1 if self.name == "result" else 0

    @property
    def nbytes(self) -> int:
        """Bytes per member."""
        return int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize


@dataclasses.dataclass(frozen=True, eq=False)
class GridModel:
    """A model as `run_grid` sees it.

    **Fields:** `name` (stored in the grid definition); `params` (the base parameter
    Module; an axis replaces one of its float fields, named by its dotted path,
    e.g. `"E"` or `"tendon.eta_t"`); `args` (model arguments that can be axes,
    name -> `(unit, default)`); `member(params, args, **settings) -> dict` (one
    member: unbatched, jittable, returns one array per `Output`); `outputs`;
    `settings` (JSON-able keyword arguments of `member`, part of the definition);
    `required` (axes that must be given); `cost(values, n) -> (n,)` (optional
    expected cost of members with axis values `values`, to group similar members);
    `check_arg(name, values)` (optional: raises `ValueError` for bad values of model
    argument `name`; default: finite and > 0, as frequencies and times are).
    """

    name: str
    params: eqx.Module
    member: Callable
    outputs: tuple
    settings: dict = dataclasses.field(default_factory=dict)
    args: dict = dataclasses.field(default_factory=dict)
    required: tuple = ()
    cost: Callable | None = None
    check_arg: Callable | None = None

    def unit(self, axis: str) -> str:
        """The unit of axis `axis` (a model argument or a parameter field)."""
        if axis in self.args:
            return self.args[axis][0]
        *head, leaf = axis.split(".")
        parent = get_field(self.params, ".".join(head)) if head else self.params
        return field_spec(parent, leaf).get("unit", "")


def param_axes(params) -> tuple[str, ...]:
    """Dotted names of the float fields of `params` that can be grid axes."""
    out = []
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if isinstance(v, eqx.Module):
            out += [f"{f.name}.{n}" for n in param_axes(v)]
        elif np.ndim(v) == 0 and np.issubdtype(np.asarray(v).dtype, np.floating):
            out.append(f.name)
    return tuple(out)


def params_record(params) -> dict:
    """`{dotted path: float}` of every float leaf of `params` (the stored definition)."""
    return {path: float(get_field(params, path)) for path in param_axes(params)}


def check_axes(model: GridModel, axes) -> dict:
    """Axes as `{name: float64 1-D array}`, checked against the model's fields."""
    if not isinstance(axes, dict) or not axes:
        raise ValueError(
            "axes must be a non-empty dict of named 1-D arrays, e.g. "
            f"{{'{(model.required or param_axes(model.params))[0]}': values}}; got "
            f"{type(axes).__name__}."
        )
    for name in model.required:
        if name not in axes:
            raise ValueError(f"axes must contain {name!r} ({model.name} model).")
    known = tuple(model.args) + param_axes(model.params)
    out = {}
    for name, values in axes.items():
        if name not in known:
            raise ValueError(f"unknown grid axis {name!r}; choose from {known}.")
        v = np.asarray(values, dtype=np.float64)
        if v.ndim == 0:
            v = v[None]
        if v.ndim != 1 or v.size == 0:
            raise ValueError(f"axis {name!r} must be a non-empty 1-D array, got {v.shape}.")
        check_finite(f"axes[{name!r}]", v)
        if name in model.args and model.check_arg is not None:
            model.check_arg(name, v)
        elif name in model.args:  # model arguments (frequencies, times) are > 0
            check_positive(f"axes[{name!r}]", v, unit=model.args[name][0])
        out[name] = v
    # Each field axis through the Module's own checks (domain, unit warning).
    fields = {k: v for k, v in out.items() if k not in model.args}
    for k, v in fields.items():
        set_fields(model.params, {k: v}).check()
    return out


def split_static(values: dict, arg_defaults: tuple):
    """`values` split into (parameter fields, model arguments with their defaults)."""
    args = dict(arg_defaults)
    args.update({k: values[k] for k in args if k in values})
    return {k: v for k, v in values.items() if k not in args}, args


# -- the string model [P14] ------------------------------------------------------


def string_member(p, args, *, n_transient, n_periods, spp, forcing, solver, rtol, atol,
                  max_steps, y0):
    """Poincaré points and X1/X2 statistics of one string trajectory [P14, eq. 17]."""
    from ..solvers import make_solver
    from ..string import solve

    f = args["freq"]
    # Save only the last n_periods periods (spp samples each): the output of a chunk
    # is O(chunk * n_periods * spp), whatever the transient length.
    ts = (n_transient + jnp.arange(n_periods * spp, dtype=float) / spp) / f
    sol = solve(p, f, ts[-1], ts, jnp.asarray(y0), forcing=forcing,
                solver=make_solver(solver), rtol=rtol, atol=atol, max_steps=max_steps,
                throw=False)
    code = result_code(sol.result)
    # A failed solve leaves inf in the unsaved samples: report NaN instead.
    ys = jnp.where(code == CODE_SUCCESS, sol.ys, jnp.nan)
    x1, x2 = ys[:, 0], ys[:, 1]
    return {
        "poincare": ys[::spp],
        "x1_max": x1.max(), "x1_min": x1.min(), "x1_mean": x1.mean(),
        "x2_max": x2.max(), "x2_min": x2.min(), "x2_mean": x2.mean(),
        "num_steps": sol.num_steps, "result": code,
    }


STATE = ("X1", "X2", "X1_dot", "X2_dot")
STAT_NAMES = ("x1_max", "x1_min", "x1_mean", "x2_max", "x2_min", "x2_mean")


def _status_outputs():
    return (
        Output("num_steps", dtype="int64", unit="-", description="solver steps"),
        Output("result", dtype="int64", unit="-",
               description="0 success, 1 out of steps, 2 other failure, -1 not run"),
    )


def string_cost(params, values: dict, n: int, settings) -> np.ndarray:
    """Proxy for the step count of string members, used to group similar members.

    Empirical, from step counts of the string model at rtol 1e-6 (Kvaerno5, PI
    control): steps grow about linearly with the simulated time `t1` and with the
    tension coefficient `alpha ~ E`, and fall weakly with the damping `beta ~ eta`
    (x4 in eta: x0.4-0.9 steps), the coefficients of docs/string.md#derived-coefficients.
    """
    fields = {k: np.broadcast_to(v, (n,)) for k, v in values.items() if k != "freq"}
    p = set_fields(params, fields)
    t1 = (settings["n_transient"] + settings["n_periods"]) / values["freq"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(t1 * np.asarray(p.alpha) * np.asarray(p.beta) ** -0.3)


def string_model(params=None, *, n_periods: int = 8, n_transient: int = 10,
                 samples_per_period: int = 8, forcing: str = "additive", y0=None,
                 solver: str = "rodas5p", rtol: float = 1e-6, atol: float = 1e-9,
                 max_steps: int = 200_000) -> GridModel:
    """The string model [P14, eq. 17] as a `GridModel` (axes: `"freq"` and any
    `StringParams` field); per member the Poincaré points at `t_k = (n_transient +
    k)/f` and the max/min/mean of `X1`, `X2` over the last `n_periods` periods
    sampled `samples_per_period` times a period, as `tendax.sweep_grid`.

    **Raises:** `ValueError` for bad counts, forcing, `y0` or non-scalar `params`.
    """
    from ..string import FORCINGS, StringParams, default_y0

    check_choice("forcing", forcing, FORCINGS)
    if not isinstance(solver, str):
        raise ValueError("a grid takes the solver by name (e.g. 'kvaerno5'), so that "
                         f"it can be stored and sent to workers; got {solver!r}.")
    params = StringParams() if params is None else params
    _check_scalar(params)
    n_periods = check_count("n_periods", n_periods, 1)
    n_transient = check_count("n_transient", n_transient, 0)
    spp = check_count("samples_per_period", samples_per_period, 1)
    if n_transient == 0 and n_periods * spp == 1:
        raise ValueError("with n_transient = 0 keep n_periods * samples_per_period >= 2.")
    max_steps = check_count("max_steps", max_steps, 1)
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    y0 = np.asarray(default_y0(forcing) if y0 is None else y0, dtype=np.float64)
    if y0.shape != (4,):
        raise ValueError(f"y0 must have shape (4,), got {y0.shape}.")
    settings = dict(n_transient=n_transient, n_periods=n_periods, spp=spp, forcing=forcing,
                    solver=solver.lower(), rtol=float(rtol), atol=float(atol),
                    max_steps=max_steps, y0=tuple(float(v) for v in y0))
    outputs = (
        Output("poincare", (n_periods, 4), unit="m, m, m/s, m/s", dims=("section", "state"),
               coords=(("state", STATE),), coord_units=(("state", ("m", "m", "m/s", "m/s")),),
               description="state at t_k = (n_transient + k)/f [P14]"),
        *(Output(k, unit="m", description=f"{k[3:]} of {k[:2].upper()} over the kept "
                 "periods") for k in STAT_NAMES),
        *_status_outputs(),
    )
    return GridModel("string", floats_as_arrays(params), string_member, outputs, settings,
                     args={"freq": ("Hz", 1.0)}, required=("freq",), cost=string_cost)


def _check_scalar(params):
    leaves = jax.tree.leaves(params)
    if any(np.ndim(v) != 0 for v in leaves):
        raise ValueError("params must have scalar fields; put varying fields in axes.")


# -- the tendon law [M12 §2] -----------------------------------------------------


def tendon_member(p, args, *, strains, tendon_model, rtol, atol, max_steps):
    """Stress and stiffness `k_t = E_t A_t / x_o` [M12, eq. 1] at the given strains:
    of the multiscale law (`tendax.tendon.stress_strain`) or its linear bound
    `E_t = V_f Ê + (1 - V_f) E_m` [M12, eq. 11] (the matrix alone in compression)."""
    from ..tendon import linear_modulus

    eps = jnp.asarray(strains)
    if tendon_model == "linear":
        E_t = jnp.where(eps >= 0, linear_modulus(p), (1 - p.V_f) * p.E_m)
        sigma, steps, ok = E_t * eps, jnp.asarray(0), jnp.asarray(True)
    else:
        from ..tendon import stress_strain

        ss = stress_strain(p, eps, rtol=rtol, atol=atol, max_steps=max_steps, throw=False)
        E_t, sigma, steps = ss.E_t, ss.sigma_t, ss.num_steps[0]
        ok = jnp.all(jnp.isfinite(sigma))
    return {
        "stiffness": E_t * p.A_t / p.x_o, "stress": sigma,
        "num_steps": steps, "result": jnp.where(ok, CODE_SUCCESS, 2),
    }


def tendon_model(params=None, *, strains=(0.01, 0.02, 0.04), tendon_model: str = "multiscale",
                 rtol: float = 1e-10, atol: float = 1e-12,
                 max_steps: int = 16_384, **renamed) -> GridModel:
    """The tendon law [M12 §2] as a `GridModel` (axes: any `TendonParams` float field);
    per member the stiffness `k_t = E_t A_t / x_o` [M12, eq. 1] (N/m) and the tissue
    stress (Pa) at `strains`, of the multiscale law (`tendon_model="multiscale"`,
    `tendax.tendon.stress_strain`) or of its linear bound (`"linear"`, [M12, eq. 11]).

    **Raises:** `ValueError` for non-scalar `params`, an unknown `tendon_model`, bad
    strains or tolerances; `TypeError` for the old keyword `law`.
    """
    from ..mtu import TENDON_MODELS
    from ..tendon import TendonParams
    from ..tendon._stress_strain import check_strain

    reject_renamed("grid.tendon_model", renamed, law="tendon_model")
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    params = TendonParams.cat_soleus() if params is None else params
    _check_scalar(params)
    s = np.asarray(strains, dtype=np.float64).reshape(-1)
    if s.size == 0:
        raise ValueError("strains must list at least one tissue strain, e.g. 0.02.")
    check_finite("strains", s)
    check_strain(s, "strains")
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    settings = dict(strains=tuple(float(v) for v in s), tendon_model=tendon_model,
                    rtol=float(rtol),
                    atol=float(atol), max_steps=check_count("max_steps", max_steps, 1))
    coords = (("strain", tuple(float(v) for v in s)),)
    units = (("strain", "-"),)
    outputs = (
        Output("stiffness", (s.size,), unit="N/m", dims=("strain",), coords=coords,
               coord_units=units, description="k_t = E_t A_t / x_o at each strain [M12, eq. 1]"),
        Output("stress", (s.size,), unit="Pa", dims=("strain",), coords=coords,
               coord_units=units,
               description="tissue stress sigma_t [M12, eq. 10]"),
        *_status_outputs(),
    )
    return GridModel("tendon", floats_as_arrays(params), tendon_member, outputs, settings)


# -- the muscle-tendon unit [M12 §3.3] -------------------------------------------


def mtu_member(p, args, *, t1, n_save, tendon_model, rtol, atol, max_steps):
    """Peak force and time to half the peak of one fixed-end contraction [M12 §3.3]."""
    from ..mtu import fixed_end_unit, solve_contraction

    ts = jnp.linspace(0.0, t1, n_save)
    r = solve_contraction(*fixed_end_unit(p, tendon_model), ts, t1, initial="slack_tendon",
                          rtol=rtol, atol=atol, max_steps=max_steps, throw=False,
                          table_throw=False)
    code = result_code(r.result)
    ok = code == CODE_SUCCESS
    return {
        "peak_force": jnp.where(ok, r.peak_force(), jnp.nan),
        "time_to_half_peak": jnp.where(ok, r.time_to_fraction(0.5), jnp.nan),
        "num_steps": r.num_steps, "result": code,
    }


def mtu_model(params=None, *, t1: float = 1.0, n_save: int = 1001,
              tendon_model: str = "multiscale", rtol: float = 1e-8, atol: float = 1e-10,
              max_steps: int = 100_000) -> GridModel:
    """The muscle-tendon unit in fixed-end contraction [M12 §3.3, eqs. 19-22] as a
    `GridModel` (axes: any float field of `MTUParams`, dotted: `"muscle.F_max"`,
    `"tendon.eta_t"`); per member the peak force (N) and the time to half the peak
    (s) of the default tetanus, from `tendax.mtu.solve_contraction` of
    `tendax.mtu.fixed_end_unit` (saved at `n_save` times).

    **Raises:** `ValueError` for non-scalar `params`, `t1 <= 0`, bad counts.
    """
    from ..mtu import TENDON_MODELS, MTUParams

    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    params = MTUParams.cat_soleus() if params is None else params
    _check_scalar(params)
    check_positive("t1", t1, unit="s")
    settings = dict(t1=float(t1), n_save=check_count("n_save", n_save, 2),
                    tendon_model=tendon_model, rtol=float(rtol), atol=float(atol),
                    max_steps=check_count("max_steps", max_steps, 1))
    outputs = (
        Output("peak_force", unit="N", description="largest saved MTU force"),
        Output("time_to_half_peak", unit="s", description="first time F reaches peak/2"),
        *_status_outputs(),
    )
    return GridModel("mtu", floats_as_arrays(params), mtu_member, outputs, settings)


# -- Lyapunov spectrum of the string model [P14] ---------------------------------


def lyapunov_member(p, args, *, n_periods, transient, n_qr, saves, forcing, last_exponent,
                    solver, rtol, atol, max_steps, y0):
    """The Lyapunov spectrum of one string trajectory (`tendax.dynamics.lyapunov_spectrum`)
    over `n_periods` forcing periods after `transient` seconds."""
    from ..dynamics import lyapunov_spectrum
    from ..solvers import make_solver
    from ..string import vector_field

    f = args["freq"]
    spec = lyapunov_spectrum(
        vector_field, jnp.asarray(y0), (p, f, forcing), t_transient=transient,
        t1=transient + n_periods / f, n_qr=n_qr, saves_per_interval=saves,
        last_exponent=last_exponent, solver=make_solver(solver), rtol=rtol, atol=atol,
        max_steps=max_steps, throw=False,
    )
    code = result_code(spec.result)
    ok = code == CODE_SUCCESS
    return {"exponents": jnp.where(ok, spec.exponents, jnp.nan),
            "mean_trace": jnp.where(ok, spec.mean_trace, jnp.nan),
            "num_steps": jnp.sum(spec.num_steps), "result": code}


def lyapunov_model(params=None, *, n_periods: int = 100, transient: float = 40.0,
                   n_qr: int = 100, saves: int = 1, forcing: str = "additive",
                   last_exponent: str = "trace", solver: str = "kvaerno5",
                   rtol: float = 1e-8, atol: float = 1e-10,
                   max_steps: int = 200_000) -> GridModel:
    """The Lyapunov spectrum of the string model [P14, eq. 17] as a `GridModel` (axes:
    `"freq"` and any `StringParams` field): per member the 4 exponents (1/s) over
    `n_periods` forcing periods after a `transient` (s), with `n_qr`
    re-orthonormalisations, and the mean Jacobian trace (1/s), from
    `tendax.dynamics.lyapunov_spectrum` (as `tendax.string.lyapunov_sweep`, with a
    window of whole periods).

    **Raises:** `ValueError` for bad counts, times, forcing or non-scalar `params`.
    """
    from ..string import FORCINGS, StringParams, default_y0

    check_choice("forcing", forcing, FORCINGS)
    check_choice("last_exponent", last_exponent, ("trace", "qr"))
    params = StringParams() if params is None else params
    _check_scalar(params)
    if transient < 0 or not np.isfinite(transient):
        raise ValueError(f"transient must be finite and >= 0 s, got {transient!r}.")
    settings = dict(n_periods=check_count("n_periods", n_periods, 1),
                    transient=float(transient), n_qr=check_count("n_qr", n_qr, 1),
                    saves=check_count("saves", saves, 1), forcing=forcing,
                    last_exponent=last_exponent, solver=str(solver).lower(),
                    rtol=float(rtol), atol=float(atol),
                    max_steps=check_count("max_steps", max_steps, 1),
                    y0=tuple(float(v) for v in np.asarray(default_y0(forcing))))
    outputs = (
        Output("exponents", (4,), unit="1/s", dims=("exponent",),
               description="Lyapunov exponents (finite-time, QR order; the last from the trace)"),
        Output("mean_trace", unit="1/s", description="time-averaged Jacobian trace"),
        *_status_outputs(),
    )
    return GridModel("lyapunov", floats_as_arrays(params), lyapunov_member, outputs,
                     settings, args={"freq": ("Hz", 1.0)}, required=("freq",),
                     cost=string_cost_lyapunov)


def string_cost_lyapunov(params, values, n, settings):
    """As `string_cost`, with the simulated time `transient + n_periods / f`."""
    return string_cost(params, values, n, {"n_transient": settings["transient"] *
                                           values["freq"], "n_periods": settings["n_periods"]})


# -- fibril damage: the rupture point of the tendon law ---------------------------


def _failure_classes():
    from ..tendon import GaussianFailure, WeibullFailure, YieldingFailure

    return {"WeibullFailure": WeibullFailure, "GaussianFailure": GaussianFailure,
            "YieldingFailure": YieldingFailure}


def _failure_structure(failure) -> str:
    """The classes of a failure distribution as the settings record them (a string:
    hashable and JSON-able): its class name, or for a `YieldingFailure`
    `"YieldingFailure(<rupture class>,<yielding class>)"`; the float fields are the
    grid's `args`."""
    name = type(failure).__name__
    if name == "YieldingFailure":
        return f"{name}({type(failure.rupture).__name__},{type(failure.yielding).__name__})"
    return name


def _failure_template(structure: str):
    """A failure distribution of `structure` with default fields (filled from `args`)."""
    classes = _failure_classes()
    name, _, parts = structure.partition("(")
    if not parts:
        return classes[name]()
    rupture, yielding = parts.rstrip(")").split(",")
    return classes[name](rupture=classes[rupture](), yielding=classes[yielding]())


def _failure_args(failure, prefix: str = "failure") -> dict:
    """`{"failure.<dotted field>": ("-", value)}` of every float field, nested ones too."""
    args = {}
    for f in dataclasses.fields(failure):
        value = getattr(failure, f.name)
        if isinstance(value, eqx.Module):
            args.update(_failure_args(value, f"{prefix}.{f.name}"))
        else:
            args[f"{prefix}.{f.name}"] = (f.metadata.get("unit", "-"), float(value))
    return args


def rupture_member(p, args, *, failure, fraction, rtol, atol, max_steps):
    """Strain and elastic force at which the damage `D` reaches `fraction`: the solve of
    `tendax.tendon.rupture_strain` / `rupture_force` (the strain ODE with the collagen
    strain `eps_c` as the independent variable, from 0 to `D^-1(fraction)`), with its
    step count. `args` holds the failure distribution's fields (`"failure.<field>"`,
    dotted for a `YieldingFailure`'s parts: `"failure.rupture.scale"`)."""
    from ..tendon._damage import rupture_solve

    fail = set_fields(_failure_template(failure),
                      {k.removeprefix("failure."): v for k, v in args.items()})
    eps, force, steps, result = rupture_solve(p, fail, fraction, rtol=rtol, atol=atol,
                                              max_steps=max_steps)
    code = result_code(result)
    ok = code == CODE_SUCCESS
    return {"rupture_force": jnp.where(ok, force, jnp.nan),
            "rupture_strain": jnp.where(ok, eps, jnp.nan),
            "num_steps": steps, "result": code}


def rupture_model(params=None, failure=None, *, fraction: float = 0.5, rtol: float = 1e-10,
                  atol: float = 1e-12, max_steps: int = 16_384) -> GridModel:
    """The rupture point of the damaged tendon law (`docs/tendon.md`, "Damage, yield and
    rupture") as a `GridModel`: axes any `TendonParams` float field (`"V_f"`, `"r_a"`,
    `"L_o"`, `"r_f"`, `"E_hat"`) and the failure distribution's fields as
    `"failure.<field>"` (`"failure.scale"`, `"failure.shape"` of a `WeibullFailure`;
    `"failure.mean"`, `"failure.std"` of a `GaussianFailure`; for a `YieldingFailure`
    `"failure.hardening"` and its parts' fields, `"failure.rupture.scale"`,
    `"failure.yielding.mean"`, ...); per member the elastic
    force (N) and the tissue strain (-) at which the fraction `fraction` of the fibrils
    has broken, as `tendax.tendon.rupture_force` and `rupture_strain`.

    **Arguments:** `params` (default `TendonParams.human_patellar()`), `failure` (default
    `WeibullFailure()`), `fraction` in (0, 1), the solver's `rtol`, `atol`, `max_steps`.

    **Raises:** `ValueError` for non-scalar `params` or `failure`, a `fraction` outside
    (0, 1), bad tolerances; `TypeError` for a failure other than `WeibullFailure`,
    `GaussianFailure` or a `YieldingFailure` of those.
    """
    from ..tendon import TendonParams

    classes = _failure_classes()
    params = TendonParams.human_patellar() if params is None else params
    failure = classes["WeibullFailure"]() if failure is None else failure
    parts = [failure] + ([failure.rupture, failure.yielding]
                         if type(failure).__name__ == "YieldingFailure" else [])
    for part in parts:
        if type(part).__name__ not in classes or (
                part is not failure and type(part).__name__ == "YieldingFailure"):
            raise TypeError(f"failure must be one of {tuple(classes)} for a grid (a "
                            "YieldingFailure of WeibullFailure/GaussianFailure parts), got "
                            f"{type(part).__name__}.")
    _check_scalar(params)
    _check_scalar(failure.check())
    fraction = float(check_finite("fraction", fraction))
    if not 0 < fraction < 1:
        raise ValueError(f"fraction (of fibrils broken) must lie in (0, 1), got {fraction!r}.")
    settings = dict(failure=_failure_structure(failure), fraction=fraction,
                    rtol=float(check_positive("rtol", rtol)),
                    atol=float(check_positive("atol", atol)),
                    max_steps=check_count("max_steps", max_steps, 1))
    args = _failure_args(failure)
    outputs = (
        Output("rupture_force", unit="N",
               description=f"elastic force A_t sigma_t where the damage D reaches {fraction:g}"),
        Output("rupture_strain", unit="-",
               description=f"tissue strain where the damage D reaches {fraction:g}"),
        *_status_outputs(),
    )
    structure = settings["failure"]

    def check_arg(name, values):
        # Through the distribution's own field domains (a hardening in [0, 1], ...).
        set_fields(_failure_template(structure),
                   {name.removeprefix("failure."): values}).check()

    return GridModel("rupture", floats_as_arrays(params), rupture_member, outputs, settings,
                     args=args, check_arg=check_arg)
