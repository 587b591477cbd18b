"""A muscle and its tendon as one parameter Module (for fits and batched grids)."""

from __future__ import annotations

from .._internal._batching import require
from .._internal._params import Params
from ..muscle import MuscleParams
from ..tendon import TendonParams


class MTUParams(Params):
    """A muscle-tendon unit: a `MuscleParams` and a `TendonParams` [M12 §3].

    Fields are addressed with dotted names (`"muscle.F_max"`, `"tendon.eta_t"`) by
    `tendax.calibrate`; batched fields of either Module form one batch.
    """

    muscle: MuscleParams
    """The Hill-type muscle [M12 §3.2]."""
    tendon: TendonParams
    """The tendon [M12 §2] (its `x_o`, `A_t`, `eta_t` and the law's fields)."""

    def __check_init__(self):
        require(self.muscle, MuscleParams, "MTUParams.muscle")
        require(self.tendon, TendonParams, "MTUParams.tendon")

    @classmethod
    def cat_soleus(cls, **overrides) -> MTUParams:
        """Cat soleus muscle [M12, Table 2] and tendon [M12, Table 1]; `overrides`
        replace `muscle` or `tendon`."""
        base = dict(muscle=MuscleParams.cat_soleus(), tendon=TendonParams.cat_soleus())
        return cls(**{**base, **overrides})
