"""JAX settings of the tendax models: each model subpackage imports this module first.

- float64: the models are stiff and their documented accuracies need rtol <= 1e-8,
  which float32 cannot reach, so the switch is made before any module creates an
  array. JAX has no per-library precision: the switch holds for the whole process
  (see the README, "Precision").
- the persistent compilation cache (`tendax._internal._cache`): compiled solves are
  kept in `~/.cache/tendax/jax` for the next process (`TENDAX_NO_COMPILE_CACHE=1`
  turns it off).

`tendax.cli` and `tendax.plot` do not import it (nor jax) until a command runs a
model, so that `tendax --help` stays fast.
"""

import jax

from . import _cache

jax.config.update("jax_enable_x64", True)
_cache.configure()
