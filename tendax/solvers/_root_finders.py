"""The stage-equation root finders of the implicit methods, one per solver preset
(`tendax.solvers.PRESETS`): diffrax's chord iteration, full Newton, and Newton that
stops on its update; each with the step-size controller's tolerances."""

from __future__ import annotations

import diffrax
import optimistix as optx

from ._lu import SmallDenseSolver

#: Newton stopping constant of `default_root_finder` (diffrax's default is 0.01).
#: Measured on the string sweep (12 frequencies x 10 s, rtol 1e-8): 0.1 halves the
#: lock-step steps (6.8k vs 12.3k) -- at 0.01 the chord iteration often runs out of
#: iterations and the step is rejected -- at an error of 1.1e-6 vs 5e-7 of the
#: amplitude (Radau at rtol 1e-11).
NEWTON_KAPPA = 0.1

#: Newton stopping constant of the `"fit"` preset: diffrax's 0.01, not the speed
#: default 0.1. A fit's line search needs a loss smooth in the parameters, and the
#: looser Newton stop leaves solver noise that stalled the string fit (measured: no
#: convergence at 0.1).
FIT_KAPPA = 0.01


def default_root_finder(kappa: float = NEWTON_KAPPA) -> optx.AbstractRootFinder:
    """diffrax's `VeryChord` (one Jacobian per step) with `SmallDenseSolver`.

    The `"chord"` preset. Its tolerances are those of the step-size controller.

    **Arguments:** `kappa`: the convergence constant (`NEWTON_KAPPA`).

    **Returns:** an optimistix root finder.
    """
    return diffrax.with_stepsize_controller_tols(diffrax.VeryChord)(
        kappa=kappa, linear_solver=SmallDenseSolver()
    )


def newton_root_finder() -> optx.AbstractRootFinder:
    """Full Newton (Jacobian refreshed every iteration) with `SmallDenseSolver`.

    The `"newton"` preset, for the muscle--tendon unit: the Jacobian of its vector
    field changes fast when the activation switches, and `VeryChord` (Jacobian frozen
    per step) then needs ~4x more steps: measured with the PI controller at rtol 1e-8
    on the cat soleus, 341 steps against 1279 (same wall time within 2x, since each
    Newton step is cheap). Fewer steps make reverse-mode gradients cheaper (their cost
    and memory scale with the steps).
    """
    return diffrax.with_stepsize_controller_tols(optx.Newton)(
        linear_solver=SmallDenseSolver()
    )


def lyapunov_root_finder() -> optx.AbstractRootFinder:
    """Full Newton that stops on the size of its update (`cauchy_termination=False`).

    The `"lyapunov"` preset. On the tangent systems of `lyapunov_spectrum` (and the
    [P14] string model itself) the chord recipe rejects about half of its steps
    because its frozen Jacobian fails to converge; full Newton takes 6-10x fewer steps
    (measured: string model at 1.75 Hz, 20 s, rtol 1e-8: 4.3k against 27.8k steps;
    Lorenz 100 time units, rtol 1e-6: 5.9k against 50k). The default Cauchy test also
    asks for a residual below `atol`, which the round-off of a stiff Jacobian (a -1e6
    1/s eigenvalue) never reaches, so every step would be rejected. lineax's default
    linear solver: the tangent states are larger than `SmallDenseSolver` unrolls.
    """
    return diffrax.with_stepsize_controller_tols(optx.Newton)(cauchy_termination=False)
