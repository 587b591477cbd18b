"""Pathology presets of the damaged tendon law: the examples of [M12] and its slides as
parameter changes of `TendonParams`, next to the trained tendon (`trained_tendon`).

[M12 §2.3] and the slides read tendon health in the microstructure: the collagen
cross-link density sets the collagen modulus `E_hat` (training raises it), the collagen
content sets `V_f` (the slides' Ehlers--Danlos-like tissue has half the healthy
fraction), and the crimp `r_a` sets the toe (training lowers it). `PATHOLOGY_CHANGES`
encodes each as a factor on the field, so it applies to any preset; `pathological_tendon`
applies one, `tendon_conditions` gives the healthy, trained and pathological tendons side
by side. The failure distribution is left as it is: no source used here gives a change of
the fibrils' failure strains for these conditions, so with fibrils that break at the same
material strain each change acts through the stress the fibrils carry (cross-links,
`V_f`) or through the strain at which they straighten (crimp).
"""

from __future__ import annotations

import equinox as eqx

from ._training import trained_tendon

PATHOLOGY_CHANGES = {
    "crosslink_loss": {
        "factors": {"E_hat": 0.5},
        "rupture_force": "lower",
        "source": "[M12 §2.3]: the collagen cross-link density sets the collagen modulus "
                  "E_hat (training raises it); the [M12] slides compare E_c = 1 and "
                  "0.5 GPa. The halving is that comparison, an illustrative size, not a "
                  "measured cross-link loss.",
    },
    "low_collagen": {
        "factors": {"V_f": 0.5},
        "rupture_force": "lower",
        "source": "[M12] slides: Ehlers-Danlos-like disease, collagen volume fraction "
                  "V_f = 25 % against a healthy 50 % (the slides' example, "
                  "`figure_curves` set 'slides diseased V_f=0.25').",
    },
    "crimp_loss": {
        "factors": {"r_a": 2.0 / 3.0},
        "rupture_force": "lower",
        "source": "[M12 §2.3]: a smaller crimp shortens the toe (training lowers r_a); "
                  "here the crimp change alone, r_a 0.075 -> 0.05 as in TRAINED_CHANGES, "
                  "without training's cross-link gain. Illustrative: neither the paper nor "
                  "the slides give a measured pathological crimp. The fibrils straighten "
                  "earlier, so they reach their failure strain at a smaller tissue strain "
                  "(rupture strain 7.5 -> 5.7 % on human_patellar) and a slightly smaller "
                  "force.",
    },
}
"""Pathological changes: per condition the factor on each `TendonParams` field, the
direction of the change of the rupture force (`rupture_force` with an unchanged failure
distribution; `tests/test_tendon_damage_cli.py`) and the source of the change. The sizes
are illustrative choices where the source says so (all but `low_collagen`)."""


def pathological_tendon(tendon, condition: str):
    """The tendon with one pathological change of `PATHOLOGY_CHANGES`.

    **Arguments:**

    - `tendon`: a `TendonParams`.
    - `condition`: `"crosslink_loss"` (`E_hat` x 0.5), `"low_collagen"` (`V_f` x 0.5,
      Ehlers--Danlos-like) or `"crimp_loss"` (`r_a` x 2/3).

    **Returns:** `tendon` with the condition's fields multiplied by its factors (the
    failure distribution, a separate argument of `rupture_force`, is unchanged).

    **Raises:** `ValueError` for another condition.
    """
    if condition not in PATHOLOGY_CHANGES:
        raise ValueError(f"condition must be one of {sorted(PATHOLOGY_CHANGES)}, got "
                         f"{condition!r}.")
    factors = PATHOLOGY_CHANGES[condition]["factors"]
    names = tuple(factors)
    return eqx.tree_at(lambda p: tuple(getattr(p, n) for n in names), tendon,
                       tuple(getattr(tendon, n) * factors[n] for n in names))


def tendon_conditions(tendon) -> dict:
    """The healthy tendon, the trained one (`trained_tendon`, [M12 §2.3]) and each
    pathological one (`pathological_tendon`), by name.

    **Arguments:** `tendon`: a `TendonParams` (the healthy tendon).

    **Returns:** `{"healthy": tendon, "trained": ..., "crosslink_loss": ...,
    "low_collagen": ..., "crimp_loss": ...}`. `TRAINED_CHANGES` are absolute values chosen
    for the cat soleus (`E_hat` 1 -> 1.5 GPa): on a preset with a stiffer collagen
    (`human_patellar`, 2.5 GPa) the "trained" tendon has a lower `E_hat`.
    """
    return {"healthy": tendon, "trained": trained_tendon(tendon),
            **{name: pathological_tendon(tendon, name) for name in PATHOLOGY_CHANGES}}
