"""Bayesian posterior of fitted parameters by NUTS: `sample_posterior`.

The same residual model as `tendax.calibrate.fit` defines the likelihood. With a
known noise variance `sigma^2` of the residuals (1 for residuals divided by the noise
level, as the ready-made fits do when given `noise=`)

    log p(z | data) = -|r(z)|^2 / (2 sigma^2) + log prior(z) + const,

and with the noise unknown (`sigma2=None`) it is integrated out under the Jeffreys
prior `p(sigma) ~ 1/sigma`, which leaves `-(n/2) log |r(z)|^2 + log prior(z)`
(Gelman et al., *Bayesian Data Analysis*, 3rd ed., §14.2; for a linear model this is
the multivariate t posterior with `n - p` degrees of freedom).

The sampler works in the fit's unconstrained coordinates `z` (log for positive
fields, logit for fractions, ...; `_transforms.py`). **The default prior is flat in
`z`**: flat in `log x` for a positive parameter (scale-invariant), flat in `x` for a
`"real"` one. It is improper: the data must bound every direction, or the chains
drift away (the summary's `r_hat` and the divergences show it). A `log_prior`
callable is a density over the *natural* values and gets the transform's Jacobian
`log|dx/dz|` added.

NUTS is numpyro's (Hoffman & Gelman 2014), with a dense mass matrix adapted in the
warm-up (the fitted directions are often correlated at |rho| ~ 0.99). Gradients run
through the diffrax solves inside the residuals: for a residual model with
`jac_mode = "forward"` (the ready-made ones, whose solves use
`diffrax.ForwardMode`) the gradient is assembled as `J^T r` from a forward-mode
Jacobian, which a custom VJP hands to NUTS. numpyro is the optional extra
`tendax[bayes]`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .._internal._errors import runtime_checks
from ._residuals import as_residuals
from ._transforms import make_spec, natural_values, pack, real_scales, unpack


@dataclasses.dataclass(frozen=True)
class Posterior:
    """NUTS samples of the free parameters and their summary (natural units)."""

    names: list
    """One label per scalar free parameter."""
    samples: np.ndarray
    """Natural values `(chains, draws, p)`."""
    z_samples: np.ndarray
    """The same draws in the unconstrained coordinates `z` `(chains, draws, p)`."""
    r_hat: np.ndarray
    """Split Gelman--Rubin `r_hat` per parameter `(p,)` (NaN for one chain)."""
    ess: np.ndarray
    """Effective sample size per parameter `(p,)` (all chains together)."""
    divergences: int
    """Divergent transitions after warm-up (should be 0)."""
    accept_prob: float
    """Mean acceptance probability after warm-up."""
    known_noise: bool
    """True when `sigma2` was given, False when the noise was integrated out."""

    @property
    def flat(self) -> np.ndarray:
        """All draws `(chains * draws, p)`."""
        return self.samples.reshape(-1, self.samples.shape[-1])

    @property
    def mean(self) -> np.ndarray:
        """Posterior mean `(p,)`."""
        return self.flat.mean(axis=0)

    @property
    def sd(self) -> np.ndarray:
        """Posterior standard deviation `(p,)`."""
        return self.flat.std(axis=0, ddof=1)

    @property
    def cov(self) -> np.ndarray:
        """Posterior covariance `(p, p)`."""
        return np.atleast_2d(np.cov(self.flat, rowvar=False))

    def quantile(self, q) -> np.ndarray:
        """Posterior quantiles, `(len(q), p)` for a sequence `q` (or `(p,)`)."""
        return np.quantile(self.flat, q, axis=0)

    def summary(self) -> str:
        """A text table: mean, sd, 2.5/50/97.5 % quantiles, r_hat, ESS."""
        q = self.quantile([0.025, 0.5, 0.975])
        lines = [f"{'parameter':>12} {'mean':>12} {'sd':>10} {'2.5%':>12} {'50%':>12} "
                 f"{'97.5%':>12} {'r_hat':>6} {'ess':>7}"]
        for i, name in enumerate(self.names):
            lines.append(f"{name:>12} {self.mean[i]:12.5g} {self.sd[i]:10.3g} {q[0, i]:12.5g} "
                         f"{q[1, i]:12.5g} {q[2, i]:12.5g} {self.r_hat[i]:6.3f} "
                         f"{self.ess[i]:7.0f}")
        c, d = self.samples.shape[:2]
        lines.append(f"{c} chain(s) x {d} draws, {self.divergences} divergences, "
                     f"mean accept {self.accept_prob:.2f}, noise "
                     f"{'known' if self.known_noise else 'integrated out (Jeffreys)'}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary (no draws)."""
        q = self.quantile([0.025, 0.5, 0.975])
        return {
            "names": list(self.names), "mean": self.mean.tolist(), "sd": self.sd.tolist(),
            "q025": q[0].tolist(), "q50": q[1].tolist(), "q975": q[2].tolist(),
            "r_hat": [None if not np.isfinite(v) else float(v) for v in self.r_hat],
            "ess": self.ess.tolist(), "divergences": self.divergences,
            "accept_prob": self.accept_prob, "shape": list(self.samples.shape),
        }


def _residual_fn(residuals, spec, params, scales, data, jac_mode):
    """`(f, r)`: `f(z)` the plain residuals, `r(z)` the same differentiable in reverse
    mode: a forward-mode model gets a custom VJP whose backward pass is `J^T ct` with
    `J` from `jax.linearize` (p columns)."""

    def f(z):
        return jnp.reshape(residuals(unpack(z, params, spec, scales), data), -1)

    if jac_mode != "forward":
        return f, f

    @jax.custom_vjp
    def r(z):
        return f(z)

    def fwd(z):
        value, lin = jax.linearize(f, z)
        jac = jax.vmap(lin, out_axes=-1)(jnp.eye(z.size))
        return value, jac

    def bwd(jac, ct):
        return (jac.T @ ct,)

    r.defvjp(fwd, bwd)
    return f, r


def sample_posterior(residuals, params, data, *, free, kinds=None, sigma2=1.0,
                     log_prior=None, num_warmup: int = 500, num_samples: int = 1000,
                     num_chains: int = 2, seed: int = 0, init_spread: float = 1.0,
                     target_accept: float = 0.8, max_tree_depth: int = 8,
                     chain_method: str = "vectorized", jac_mode: str | None = None,
                     progress: bool = True) -> Posterior:
    """Sample the posterior of the free fields of `params` by NUTS (module docstring).

    **Arguments:**

    - `residuals`, `data`, `free`, `kinds`, `jac_mode`: as `tendax.calibrate.fit`.
    - `params`: the fit (e.g. `FitResult.params`); the chains start at draws from its
      Gauss--Newton covariance scaled by `init_spread` (0: all at `params`).
    - `sigma2`: noise variance of the residuals (default 1: residuals in units of the
      noise level); None integrates an unknown noise level out (Jeffreys prior).
    - `log_prior`: `log_prior(params) -> scalar`, a log density over the natural
      values of the free fields (default None: flat in `z`).
    - `num_warmup`, `num_samples`, `num_chains`: per chain; chains run vectorised.
    - `seed`, `target_accept`, `max_tree_depth`: of the sampler.
    - `chain_method`: numpyro's `"vectorized"` (chains under `jax.vmap`, one
      program), `"sequential"` or `"parallel"` (one device per chain).
    - `progress`: numpyro's progress bar.

    **Returns:** a `Posterior` (draws in natural and `z` units, `r_hat`, ESS,
    divergences, `summary()`).

    **Raises:** `ValueError` for bad sampler sizes, `sigma2 <= 0`, a scalar loss, or
    residuals not finite at `params`; `ImportError` without numpyro (install
    `tendax[bayes]`).
    """
    try:
        import numpyro  # noqa: F401
        from numpyro.diagnostics import effective_sample_size, split_gelman_rubin
        from numpyro.infer import MCMC, NUTS
    except ImportError:  # pragma: no cover - the extra is part of the test install
        raise ImportError(
            "sample_posterior needs numpyro: pip install 'tendax[bayes]'."
        ) from None
    for name, v, lo in (("num_warmup", num_warmup, 0), ("num_samples", num_samples, 1),
                        ("num_chains", num_chains, 1)):
        if int(v) != v or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}.")
    if sigma2 is not None and not float(sigma2) > 0:
        raise ValueError(f"sigma2 must be > 0 (or None to integrate it out), got {sigma2!r}.")
    residuals = as_residuals(residuals)
    if jac_mode is None:
        jac_mode = residuals.jac_mode
    spec = make_spec(params, free, kinds)
    params = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), params)
    scales = real_scales(params, spec)
    data = jax.tree.map(jnp.asarray, data)
    z0 = pack(params, spec, scales)
    f, r_of_z = _residual_fn(residuals, spec, params, scales, data, jac_mode)
    jacobian = jax.jacfwd if jac_mode == "forward" else jax.jacrev
    # The checks of traced values give NaN instead of raising through a host callback
    # (as in the fit's `Evaluator`): the programs are then callback-free and the
    # persistent cache keeps them (the sampler's is the largest of a calibration). In
    # the chains a NaN potential is a divergence, which the summary reports.
    with runtime_checks(False):
        r0, jac0 = jax.jit(lambda z: (f(z), jacobian(f)(z)))(z0)
    if r0.ndim != 1 or r0.size <= z0.size:
        raise ValueError("sample_posterior needs a vector of more residuals than "
                         f"parameters, got shape {r0.shape} for {z0.size} parameters.")
    if not (np.all(np.isfinite(r0)) and np.all(np.isfinite(jac0))):
        raise ValueError("the residuals or their Jacobian are not finite at params; "
                         "start from a fit.")
    n = r0.size

    def natural(z):
        return natural_values(z, spec, scales)

    def potential(z):
        r = r_of_z(z)
        rss = r @ r
        u = 0.5 * rss / sigma2 if sigma2 is not None else 0.5 * n * jnp.log(rss)
        if log_prior is not None:
            # Density over natural values -> density over z: + log|dx/dz| (diagonal).
            dxdz = jax.jvp(natural, (z,), (jnp.ones_like(z),))[1]
            u = u - log_prior(unpack(z, params, spec, scales)) - jnp.sum(jnp.log(jnp.abs(dxdz)))
        return u

    # Chains start at draws from the Gauss--Newton (Laplace) approximation.
    r0, jac0 = np.asarray(r0), np.asarray(jac0)
    s2 = float(sigma2) if sigma2 is not None else float(r0 @ r0) / (n - z0.size)
    cov = s2 * np.linalg.pinv(jac0.T @ jac0)
    rng = np.random.default_rng(seed)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    root = v * np.sqrt(np.clip(w, 0.0, None))
    jitter = rng.normal(size=(int(num_chains), z0.size)) @ root.T
    z_init = np.asarray(z0)[None, :] + init_spread * jitter
    kernel = NUTS(potential_fn=potential, dense_mass=True, target_accept_prob=target_accept,
                  max_tree_depth=max_tree_depth)
    mcmc = MCMC(kernel, num_warmup=int(num_warmup), num_samples=int(num_samples),
                num_chains=int(num_chains), chain_method=chain_method,
                progress_bar=progress)
    with runtime_checks(False):  # traced, lowered and compiled inside the run
        mcmc.run(jax.random.PRNGKey(seed),
                 init_params=jnp.asarray(z_init if num_chains > 1 else z_init[0]),
                 extra_fields=("diverging", "accept_prob"))
    zs = np.asarray(mcmc.get_samples(group_by_chain=True)).reshape(
        int(num_chains), int(num_samples), z0.size)
    xs = np.asarray(jax.vmap(jax.vmap(natural))(jnp.asarray(zs)))
    extra = mcmc.get_extra_fields()
    r_hat = (np.asarray(split_gelman_rubin(xs)) if num_chains > 1
             else np.full(z0.size, np.nan))
    return Posterior(
        names=spec.labels(), samples=xs, z_samples=zs, r_hat=r_hat,
        ess=np.asarray(effective_sample_size(xs)),
        divergences=int(np.sum(np.asarray(extra["diverging"]))),
        accept_prob=float(np.mean(np.asarray(extra["accept_prob"]))),
        known_noise=sigma2 is not None,
    )
