"""What a fit asks of a residual: `AbstractResiduals` and its record and shooting kinds.

Every fit (`fit`, `multistart`, `fit_batch`, `covariance`, `profile`,
`sample_posterior`, `fit_shooting`) takes an `AbstractResiduals`, or any plain callable
`residuals(params, data) -> array`, which it wraps in `FunctionResiduals`. The
ready-made residuals (`StringResiduals`, `TendonResiduals`, `MTUResiduals`) implement
the record and shooting kinds, so continuation and multiple shooting can fit them.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import ClassVar

import jax
import jax.numpy as jnp


class AbstractResiduals(abc.ABC):
    """Scaled residuals `r(params, data)` (noise units when the noise is known).

    `jac_mode`: `"reverse"` (`jax.vjp` rows, the default) or `"forward"` (`jax.linearize`
    columns, for solves differentiated in forward mode); `n_channels`: channels
    interleaved in the residual vector (the runs test counts them apart).
    """

    jac_mode: ClassVar[str] = "reverse"
    n_channels: ClassVar[int] = 1

    @abc.abstractmethod
    def __call__(self, params, data):
        """The residual vector (or a scalar loss) at `params`."""

    def observed(self, data):
        """The scaled observations in the layout of the residuals, or None (the verdict
        then skips the tests that need them)."""
        del data

    def residuals_and_jacobian(self, z, to_params, data, jac_mode: str):
        """`(r, J = dr/dz)` at the unconstrained point `z`, `to_params(z)` the params it
        stands for: residuals `(n,)` and `(n, p)`, or a scalar loss and its gradient
        `(p,)`. Generic here; a residual with structure (multiple shooting's block-sparse
        `J`) overrides it."""

        def f(zz):
            return self(to_params(zz), data)

        if jac_mode == "forward":
            r, lin = jax.linearize(f, z)
            jac = jax.vmap(lin, out_axes=-1)(jnp.eye(z.size))
        else:
            r, vjp = jax.vjp(f, z)
            if r.ndim == 0:
                return r, vjp(jnp.ones_like(r))[0]
            basis = jnp.eye(r.size).reshape((r.size,) + r.shape)
            jac = jax.vmap(lambda c: vjp(c)[0])(basis)
        if r.ndim == 0:
            return r, jac
        return r.reshape(-1), jac.reshape(r.size, z.size)


class AbstractRecordResiduals(AbstractResiduals):
    """Residuals of a time record, which continuation (`fit_shooting(method=
    "continuation")`) can fit on a growing window."""

    @abc.abstractmethod
    def record(self, data) -> dict:
        """`{"ts", "obs" (N, C), "scale" (C,), "y0", "t1"}` of the record."""

    @abc.abstractmethod
    def window(self, data, n: int):
        """The data of the first `n` samples."""


class AbstractShootingResiduals(AbstractRecordResiduals):
    """Residuals of a time record whose model can start mid-record: multiple shooting
    (`fit_shooting(method="shooting")`)."""

    @abc.abstractmethod
    def segment(self, params, data, t0, t1, y0, ts):
        """`(predictions at ts (m + 1, C), states at ts (m + 1, S))` from state `y0`
        at `t0` to `t1` (`ts[-1] = t1`)."""

    @abc.abstractmethod
    def shooting_guess(self, params, data, idx):
        """Initial guesses `(len(idx), S)` of the states at the samples `idx`."""


@dataclasses.dataclass(frozen=True)
class FunctionResiduals(AbstractResiduals):
    """A plain callable `fn(params, data) -> array` as residuals (reverse mode)."""

    fn: Callable

    def __call__(self, params, data):
        return self.fn(params, data)


def as_residuals(residuals) -> AbstractResiduals:
    """`residuals` itself, or a plain callable wrapped in `FunctionResiduals`.

    **Raises:** `ValueError` for anything else.
    """
    if isinstance(residuals, AbstractResiduals):
        return residuals
    if callable(residuals):
        return FunctionResiduals(residuals)
    raise ValueError("residuals must be a tendax.calibrate.AbstractResiduals or a callable "
                     f"residuals(params, data) -> array, got {type(residuals).__name__}.")
