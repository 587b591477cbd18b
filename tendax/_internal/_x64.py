"""float64 for the tendax models: each model subpackage imports this module first.

The models are stiff and their documented accuracies need rtol <= 1e-8, which float32
cannot reach, so the switch is made before any module creates an array. JAX has no
per-library precision: the switch holds for the whole process (see the README,
"Precision"). `tendax.cli` and `tendax.plot` do not import it (nor jax) until a
command runs a model, so that `tendax --help` stays fast.
"""

import jax

jax.config.update("jax_enable_x64", True)
