"""Ready-made fits of the tendax models to measured curves.

- `fit_string`: the string model [P14, eq. 17] to a measured `X1`/`X2` time series;
- `fit_tendon`: the multiscale tendon law [M12 §2, eqs. 1--3, 10] to a stress--strain
  or a force--stiffness curve (Rack & Westbury 1984 style, [M12, Fig. 2]);
- `fit_mtu`: the muscle--tendon unit [M12 §3.3, eq. 22] to a fixed-end force trace.

Each is `tendax.calibrate.fit` (or `multistart`) with a residual callable of this
module: a frozen dataclass, so equal settings hash equal and reuse the compiled fit.
Residuals are divided by a per-channel scale (the given noise level, or the RMS of
the channel), so channels of different units weigh alike and the Gauss--Newton
`sigma^2` is in those units.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from .._internal._csv import Curve, check_lengths, record_column, record_freq
from ..mtu import MTUParams
from ._fit import fit
from ._multistart import multistart
from ._residuals import AbstractResiduals, AbstractShootingResiduals
from ._shooting import fit_shooting

STRING_FREE = ("E", "eta")

SHOOTING_PERIODS = 4.0
"""`fit_string(method="auto")` fits by multiple shooting when the record spans more
than this many periods of the longitudinal mode at the start."""
SEGMENT_PERIODS = 2.0
"""Periods of the longitudinal mode per shooting segment (default `n_segments`): a
start within ~25 % of the frequency drifts less than half a cycle in a segment."""
TENDON_FREE = ("r_a", "r_f", "E_hat")
MTU_FREE = ("muscle.F_max", "tendon.eta_t")


def _column(data, names, what, dimension):
    # finite, 1-D, >= 2 samples, a unit of this dimension (_data.py)
    return record_column(data, names, what, dimension)


def _scale(values, noise, name):
    if noise is not None:
        if not np.all(np.asarray(noise) > 0):
            raise ValueError(f"noise for {name} must be > 0, got {noise!r}.")
        return float(noise)
    rms = float(np.sqrt(np.mean(np.square(values))))
    if not rms > 0:
        raise ValueError(f"the {name} data are all zero; pass its noise level instead.")
    return rms


def _fit_solver(solver):
    """The solver of a fit: the `"fit"` preset (diffrax's Newton constant 0.01, for a
    loss smooth in the parameters; see `tendax.solvers.FIT_KAPPA`)."""
    from ..solvers import make_solver

    return make_solver(solver, preset="fit")


# The Gauss--Newton Jacobian of a few parameters wants forward mode: on the string
# model it compiles in half the time of the reverse-mode Jacobian and runs 4x faster.
# So the residuals run each model's public core solve with diffrax.ForwardMode().


def _run(residuals, params0, data, free, n_starts, noise, kwargs):
    kwargs.setdefault("noise_known", noise is not None)
    if n_starts > 1:
        return multistart(residuals, params0, data, free=free, n_starts=n_starts, **kwargs)
    return fit(residuals, params0, data, free=free, **kwargs)


# ----------------------------------------------------------------- string model


@dataclasses.dataclass(frozen=True)
class StringResiduals(AbstractShootingResiduals):
    """Scaled residuals of `X1`, `X2` against the string model [P14, eq. 17]: the solve
    of `tendax.string.simulate` (same vector field, solver and controller) in forward
    mode (`tendax.string.solve` with `diffrax.ForwardMode()`)."""

    forcing: str = "additive"
    solver: str | None = None
    rtol: float = 1e-7
    atol: float = 1e-10
    max_steps: int = 16_384
    jac_mode = "forward"
    n_channels = 2

    def observed(self, data):
        """The scaled observations in the layout of the residuals."""
        return (data["obs"] / data["scale"][None, :]).reshape(-1)

    def predict(self, params, data):
        """Model `(X1, X2)` at `data["ts"]`, shape `(N, 2)`."""
        import diffrax

        from ..string import solve

        sol = solve(
            params, data["freq"], data["t1"], data["ts"], data["y0"], forcing=self.forcing,
            solver=_fit_solver(self.solver), rtol=self.rtol, atol=self.atol,
            max_steps=self.max_steps, adjoint=diffrax.ForwardMode(),
        )
        return sol.ys[:, :2]

    # Record interface of multiple shooting and continuation (`fit_shooting`).

    def record(self, data):
        """Times, observations `(N, 2)`, channel scales, initial state, end time."""
        return {"ts": data["ts"], "obs": data["obs"], "scale": data["scale"],
                "y0": data["y0"], "t1": data["t1"]}

    def window(self, data, n):
        """The data of the first `n` samples (end time the `n`-th sample)."""
        out = dict(data, ts=data["ts"][:n], obs=data["obs"][:n])
        out["t1"] = jnp.asarray(float(np.asarray(data["ts"])[n - 1]))
        return out

    def segment(self, params, data, t0, t1, y0, ts):
        """`(X1, X2)` `(m, 2)` and the states `(m, 4)` at `ts` from `y0` at `t0` (same
        solve as `predict`)."""
        import diffrax

        from ..string import solve

        ys = solve(
            params, data["freq"], t1, ts, y0, forcing=self.forcing,
            solver=_fit_solver(self.solver), rtol=self.rtol, atol=self.atol,
            max_steps=self.max_steps, adjoint=diffrax.ForwardMode(), t0=t0,
        ).ys
        return ys[:, :2], ys

    def shooting_guess(self, params, data, idx):
        """States `(len(idx), 4)` at samples `idx`: `X1`, `X2` and their rates from a
        quadratic fit of the data at the sample and its two neighbours."""
        ts, obs = np.asarray(data["ts"]), np.asarray(data["obs"])
        out = []
        for i in np.asarray(idx, dtype=int):
            j = np.clip(np.arange(i - 1, i + 2), 0, ts.size - 1)
            j = np.unique(j)
            dt = ts[j] - ts[i]
            coef = np.polyfit(dt, obs[j], deg=min(2, j.size - 1))  # (deg+1, 2)
            out.append(np.concatenate([coef[-1], coef[-2]]))
        return np.asarray(out)

    def __call__(self, params, data):
        # scale (2,) is per channel: explicit broadcast over the N samples.
        r = (self.predict(params, data) - data["obs"]) / data["scale"][None, :]
        return r.reshape(-1)


def string_data(data, *, freq=None, t1=None, y0=None, noise=None) -> dict:
    """The data pytree of `StringResiduals` from a curve with columns `t`, `X1`, `X2`.

    **Arguments:** `data` a `Curve` or mapping; `freq` forcing frequency (Hz, default
    `data.meta["freq"]`); `t1` end time (default the last `t`); `y0` initial state
    (default zeros); `noise` `(sigma_X1, sigma_X2)` (m) or None (channel RMS).

    **Raises:** `ValueError` for a missing column or frequency, `t` not starting at
    or after 0.
    """
    t = _column(data, ("t",), "the string fit", "time")
    x1 = _column(data, ("X1",), "the string fit", "length")
    x2 = _column(data, ("X2",), "the string fit", "length")
    check_lengths(data, "the string fit", t=t, X1=x1, X2=x2)
    freq = record_freq(data, freq)
    if t[0] < 0:
        raise ValueError(f"times must be >= 0, got t[0] = {t[0]}.")
    n1, n2 = (None, None) if noise is None else noise
    scale = np.array([_scale(x1, n1, "X1"), _scale(x2, n2, "X2")])
    return {
        "ts": jnp.asarray(t), "obs": jnp.asarray(np.stack([x1, x2], axis=1)),
        "scale": jnp.asarray(scale), "freq": jnp.asarray(float(freq)),
        "t1": jnp.asarray(float(t[-1] if t1 is None else t1)),
        "y0": jnp.zeros(4) if y0 is None else jnp.asarray(y0, dtype=float),
    }


def fit_string(data, params0=None, *, free=STRING_FREE, freq=None, t1=None, y0=None,
               noise=None, forcing="additive", solver=None, rtol=1e-7, atol=1e-10,
               n_starts=1, method="auto", n_segments=None, **kwargs):
    """Fit `StringParams` fields (default `E`, `eta`) to a measured `X1`/`X2` series.

    In the model `X1` follows `alpha/beta ~ E/eta` (the transverse mode is overdamped)
    and `X2` follows `omega_n^2 ~ E/M` [P14, eq. 13], so of `E`, `eta`, `M` only two
    combinations are identifiable: freeing all three gives correlations near +-1,
    which `FitResult.uncertainty` shows.

    **Arguments:** `data` a `Curve`/mapping with `t` (s), `X1`, `X2` (m); `params0`
    start (default `StringParams()`); `free`; `freq`, `t1`, `y0`, `noise` as
    `string_data`; `forcing`, `solver`, `rtol`, `atol` as `tendax.string.simulate`;
    `n_starts > 1` runs `multistart`; `method` `"single"` (one solve of the whole
    record), `"shooting"` (multiple shooting, `tendax.calibrate.fit_shooting`),
    `"continuation"` or `"auto"`: multiple shooting when the record spans more than
    `SHOOTING_PERIODS` periods of the longitudinal mode at `params0`
    (`omega_n` [P14, eq. 13]), where the phase of `X2` makes the plain loss
    multimodal; `n_segments` (default: one per `SEGMENT_PERIODS` periods, 2 to 16);
    `kwargs` go to `fit` (`steps`, `progress`, ...).

    **Returns:** a `FitResult` (`method` says which was used).
    """
    from ..string import StringParams

    params0 = StringParams() if params0 is None else params0
    d = string_data(data, freq=freq, t1=t1, y0=y0, noise=noise)
    residuals = StringResiduals(forcing=forcing, solver=solver, rtol=rtol, atol=atol)
    periods = float(d["t1"]) * float(np.sqrt(params0.omega_n2)) / (2 * np.pi)
    if method == "auto":
        method = "shooting" if periods > SHOOTING_PERIODS else "single"
    if method == "single":
        return _run(residuals, params0, d, free, n_starts, noise, kwargs)
    if n_segments is None:
        n_segments = int(np.clip(np.ceil(periods / SEGMENT_PERIODS), 2, 16))
        n_segments = min(n_segments, len(np.asarray(d["ts"])) // 2)
    kwargs.setdefault("noise_known", noise is not None)
    return fit_shooting(residuals, params0, d, free=free, method=method,
                        n_segments=n_segments, n_starts=n_starts, **kwargs)


# ----------------------------------------------------------------- tendon law


@dataclasses.dataclass(frozen=True)
class TendonResiduals(AbstractResiduals):
    """Scaled residuals of the tendon law: `"stress"` (`sigma_t(eps)`,
    `tendax.tendon.stress_strain`) or `"stiffness"` (`k_t` at measured forces,
    `tendax.tendon.force_stiffness`) [M12, eqs. 1, 10, Fig. 2]; forward-mode solves."""

    kind: str = "stress"
    rtol: float = 1e-8
    atol: float = 1e-10
    jac_mode = "forward"

    def observed(self, data):
        """The scaled observations in the layout of the residuals."""
        return data["y"] / data["scale"]

    def predict(self, params, data):
        """Model stress (Pa) at the strains `data["x"]`, or stiffness (N/m) at forces."""
        from ..tendon import force_stiffness, stress_strain

        kw = dict(rtol=self.rtol, atol=self.atol, adjoint="forward", throw=False)
        if self.kind == "stress":
            return stress_strain(params, data["x"], **kw).sigma_t
        return force_stiffness(params, data["x"], **kw)

    def __call__(self, params, data):
        return (self.predict(params, data) - data["y"]) / data["scale"]


def tendon_data(data, *, noise=None):
    """`(kind, data pytree)` for `TendonResiduals` from a curve with `strain`,`stress`
    or `force`,`stiffness` columns.

    **Raises:** `ValueError` when neither pair of columns is present.
    """
    names = data.names if isinstance(data, Curve) else list(data)
    if "strain" in names and "stress" in names:
        kind, pair, dims = "stress", ("strain", "stress"), ("dimensionless", "stress")
    elif "force" in names and "stiffness" in names:
        kind, pair, dims = "stiffness", ("force", "stiffness"), ("force", "stiffness")
    else:
        raise ValueError(
            "the tendon fit needs columns strain [-], stress [Pa] or force [N], "
            f"stiffness [N/m]; found {names}."
        )
    x, y = (_column(data, (c,), "the tendon fit", d) for c, d in zip(pair, dims, strict=True))
    check_lengths(data, "the tendon fit", **{pair[0]: x, pair[1]: y})
    d = {"x": jnp.asarray(x), "y": jnp.asarray(y), "scale": jnp.asarray(_scale(y, noise, kind))}
    return kind, d


def fit_tendon(data, params0=None, *, free=TENDON_FREE, noise=None, rtol=1e-8, atol=1e-10,
               n_starts=1, **kwargs):
    """Fit `TendonParams` fields (default `r_a`, `r_f`, `E_hat`) to a tendon curve.

    A stress--strain curve (`strain`, `stress`) is compared with `sigma_t(eps)`, a
    force--stiffness curve (`force`, `stiffness`) with `k_t(F)` [M12, Fig. 2]. Past
    the toe the slope is `V_f Ê + (1 - V_f) E_m` [M12, eq. 11] and `E_m` is small, so
    `V_f` and `E_hat` are nearly interchangeable: free both and the uncertainty shows
    it.

    **Arguments:** `data` a `Curve`/mapping; `params0` (default
    `TendonParams.cat_soleus()`); `free`; `noise` the data noise level (SI) or None;
    `rtol`, `atol` of the strain ODE; `n_starts`, `kwargs` as `fit_string`.

    **Returns:** a `FitResult`.
    """
    from ..tendon import TendonParams

    params0 = TendonParams.cat_soleus() if params0 is None else params0
    kind, d = tendon_data(data, noise=noise)
    residuals = TendonResiduals(kind=kind, rtol=rtol, atol=atol)
    return _run(residuals, params0, d, free, n_starts, noise, kwargs)


# ----------------------------------------------------------------- muscle-tendon unit


@dataclasses.dataclass(frozen=True)
class MTUResiduals(AbstractShootingResiduals):
    """Scaled residuals of the fixed-end force trace [M12 §3.3, eq. 22]: the solve of
    `tendax.mtu.fixed_end_contraction` (tetanic command `h(t) - h(t - 0.5)`, same
    vector field, tendon table, solver and controller) in forward mode."""

    tendon_model: str = "multiscale"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_steps: int = 16_384
    jac_mode = "forward"

    def observed(self, data):
        """The scaled observations in the layout of the residuals."""
        return data["force"] / data["scale"]

    def record(self, data):
        """Times, observations `(N, 1)`, scale, initial state (rest), end time (the
        record interface of `fit_shooting`). The shooting state is `(eps_t, n_e, n_a)`
        with the tendon strain `eps_t = (x - x_o) / x_o` in place of the fiber length:
        at rest it is 0 whatever the parameters, and all three are O(0.01-1)."""
        return {"ts": data["ts"], "obs": data["force"][:, None],
                "scale": jnp.reshape(data["scale"], (1,)), "y0": jnp.zeros(3),
                "t1": data["t1"]}

    def window(self, data, n):
        """The data of the first `n` samples (end time the `n`-th sample)."""
        out = dict(data, ts=data["ts"][:n], force=data["force"][:n])
        out["t1"] = jnp.asarray(float(np.asarray(data["ts"])[n - 1]))
        return out

    def _solve(self, params, ts, t1, **start):
        import diffrax

        from ..mtu import fixed_end_unit, solve_contraction

        # table_throw=False: a failed table solve gives a NaN loss (the line search
        # backs off) instead of an error in the middle of a fit.
        return solve_contraction(
            *fixed_end_unit(params, self.tendon_model), ts, t1, initial="slack_tendon",
            solver=_fit_solver(None), rtol=self.rtol, atol=self.atol,
            max_steps=self.max_steps, adjoint=diffrax.ForwardMode(), table_throw=False,
            **start,
        )

    @staticmethod
    def _shooting_state(params, res):
        """`(eps_t, n_e, n_a)` `(m, 3)` of a fixed-end `ContractionResult`
        ([M12, eq. 21]: `x - x_o = l_o - l`)."""
        eps = (params.muscle.l_o - res.fiber_length) / params.tendon.x_o
        return jnp.concatenate([eps[:, None], res.state[:, 1:]], axis=-1)

    def segment(self, params, data, t0, t1, y0, ts):
        """Force `(m, 1)` and states `(eps_t, n_e, n_a)` `(m, 3)` at `ts` from the state
        `y0` at `t0` (the solve of `predict`, started mid-record)."""
        l = params.muscle.l_o - params.tendon.x_o * y0[0]
        start = jnp.concatenate([jnp.reshape(l / params.muscle.l_opt, (1,)), y0[1:]])
        res = self._solve(params, ts, t1, y0=start, t0=t0)
        return res.tendon_force[:, None], self._shooting_state(params, res)

    def shooting_guess(self, params, data, idx):
        """States `(len(idx), 3)` at the samples `idx` of the solve at `params` (the
        state is not observed: the force mixes the tendon strain and its rate)."""
        from ..mtu import fixed_end_contraction

        fec = fixed_end_contraction(params.muscle, params.tendon, t1=float(data["t1"]),
                                    ts=np.asarray(data["ts"]),
                                    tendon_model=self.tendon_model)
        ys = np.asarray(self._shooting_state(params, fec))
        return ys[np.asarray(idx, dtype=int)]

    def predict(self, params, data):
        """Model MTU force `F = F_kt(x) + eta_t x'` (N) at `data["ts"]` [M12, eq. 20]."""
        return self._solve(params, data["ts"], data["t1"]).tendon_force

    def __call__(self, params, data):
        return (self.predict(params, data) - data["force"]) / data["scale"]


def mtu_data(data, *, t1=None, noise=None) -> dict:
    """Data pytree of `MTUResiduals` from a curve with `t` (s) and `force` (N)."""
    t = _column(data, ("t",), "the mtu fit", "time")
    force = _column(data, ("force",), "the mtu fit", "force")
    check_lengths(data, "the mtu fit", t=t, force=force)
    if t[0] < 0:
        raise ValueError(f"times must be >= 0, got t[0] = {t[0]}.")
    return {
        "ts": jnp.asarray(t), "force": jnp.asarray(force),
        "scale": jnp.asarray(_scale(force, noise, "force")),
        "t1": jnp.asarray(float(t[-1] if t1 is None else t1)),
    }


MTU_SEGMENTS = 4
"""Default shooting segments of `fit_mtu(method="shooting")`."""


def fit_mtu(data, params0=None, *, free=MTU_FREE, tendon_model="multiscale", t1=None,
            noise=None, rtol=1e-8, atol=1e-10, n_starts=1, method="single", n_segments=None,
            **kwargs):
    """Fit muscle and tendon fields (default `F_max`, `eta_t`) to a fixed-end force trace.

    The trace is the reaction `F(t)` of a fixed-end tetanic contraction
    [M12 §3.3]. `eta_m` and `eta_t` enter eq. 22 only as `eta_m + eta_t`, so free at
    most one of them.

    **Arguments:** `data` a `Curve`/mapping with `t` (s), `force` (N); `params0` an
    `MTUParams` (default `MTUParams.cat_soleus()`); `free` dotted names;
    `tendon_model` `"multiscale"`/`"linear"`; `t1`, `noise`; `rtol`, `atol` of the
    FEC solve; `n_starts`, `kwargs` as `fit_string`; `method` `"single"`,
    `"shooting"` (multiple shooting, segments started from the solve at `params0`,
    `n_segments` default `MTU_SEGMENTS`) or `"continuation"`
    (`tendax.calibrate.fit_shooting`). The fixed-end trace is a transient without the
    phase ambiguity of an oscillation, and single shooting was measured to reach the
    truth from starts where shooting costs more (`benchmarks/calibration.py`), so
    single is the default.

    **Returns:** a `FitResult` whose `params` is an `MTUParams`.
    """
    params0 = MTUParams.cat_soleus() if params0 is None else params0
    if not isinstance(params0, MTUParams):
        raise ValueError(f"params0 must be an MTUParams, got {type(params0).__name__}.")
    d = mtu_data(data, t1=t1, noise=noise)
    residuals = MTUResiduals(tendon_model=tendon_model, rtol=rtol, atol=atol)
    if method != "single":
        kwargs.setdefault("noise_known", noise is not None)
        if n_segments is None:
            n_segments = min(MTU_SEGMENTS, len(np.asarray(d["ts"])) // 2)
        return fit_shooting(residuals, params0, d, free=free, method=method,
                            n_segments=n_segments, n_starts=n_starts, **kwargs)
    return _run(residuals, params0, d, free, n_starts, noise, kwargs)
