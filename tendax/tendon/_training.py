"""The trained tendon of [M12 §2.3]: the one definition that every model and figure uses.

`tendax.mtu` imports it for the [M12 §4.2] fixed-end comparison and the tendon
figures (`figure_curves`) for their "trained" curve, so the two always agree.
"""

from __future__ import annotations

import equinox as eqx

TRAINED_CHANGES = {"E_hat": 1.5e9, "r_a": 0.05}
"""Trained-tendon changes used for the [M12 §4.2] comparison (**our choice**: the
figures with the paper's values are missing from the extracted text). [M12 §2.3]:
training raises the collagen cross-link density (higher `Ê`: 1 -> 1.5 GPa) and
lowers the crimp (smaller `r_a`: 0.075 -> 0.05, toe limit `pi^2 r_a^2` 5.6 % ->
2.5 %), with no change of collagen content (`V_f`, `A_t` kept)."""


def trained_tendon(tendon):
    """The tendon after training [M12 §2.3, §4.2].

    **Arguments:**

    - `tendon`: a `TendonParams`.

    **Returns:** `tendon` with `E_hat` and `r_a` replaced by `TRAINED_CHANGES`.
    """
    return eqx.tree_at(lambda p: (p.E_hat, p.r_a), tendon,
                       (TRAINED_CHANGES["E_hat"], TRAINED_CHANGES["r_a"]))
