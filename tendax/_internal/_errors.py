"""Errors raised by tendax."""

from __future__ import annotations

import diffrax
import numpy as np


class SolverError(RuntimeError):
    """An ODE solve failed (e.g. it ran out of steps); the message says what to change."""


def raise_if_failed(result, *, what: str, max_steps: int) -> None:
    """Raise `SolverError` if a (possibly batched) diffrax result code is not success.

    **Arguments:**

    - `result`: `diffrax.RESULTS` value or its batched array form.
    - `what`: a description of the solve for the message.
    - `max_steps`: the step budget the solve ran with.
    """
    codes = np.asarray(result._value)
    ok = codes == diffrax.RESULTS.successful._value
    if np.all(ok):
        return
    bad = int(np.argmax(~ok.reshape(-1)))
    code = int(codes.reshape(-1)[bad])
    if code == diffrax.RESULTS.max_steps_reached._value:
        raise SolverError(
            f"{what}: the solver ran out of steps (max_steps={max_steps}) for batch "
            f"member {bad}. Raise max_steps, shorten t1, or loosen rtol/atol."
        )
    msg = diffrax.RESULTS[code] if hasattr(diffrax.RESULTS, "__getitem__") else code
    raise SolverError(f"{what}: the solve failed for batch member {bad}: {msg}.")
