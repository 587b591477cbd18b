"""Test configuration: float64 everywhere, no silent rank promotion, headless plots.

`import tendax` enables float64 itself (see the README, "Precision"); setting it here
as well keeps a test that builds arrays before importing tendax in float64.
`jax_numpy_rank_promotion="raise"` makes an accidental broadcast of arrays of
different ranks (e.g. `(N,)` against `(N, 1)`) an error instead of a wrong shape.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
