"""The muscle-tendon unit in fixed-end contraction [M12 §3.3, eqs. 19-22].

Public namespace; see `../shared/spec/MODELS.md` §3. The tendon force tables are
`tendax.tendon.TendonTable`s (`tendax.tendon.force_table`, `linear_force_table`);
the linear stiffness [M12, eq. 11] is `tendax.tendon.linear_stiffness`.
"""

from ..muscle._activation import Ramp as Ramp
from ..muscle._activation import Samples as Samples
from ..muscle._activation import tetanus as tetanus
from ..muscle._activation import twitch as twitch
from ..muscle._hill import solve_velocity as solve_velocity
from ..plot._mtu import plot_fec as plot_fec
from ..plot._mtu import plot_muscle_curves as plot_muscle_curves
from ..plot._mtu import plot_tendon_tables as plot_tendon_tables
from ._fixed_end import DEFAULT_SOLVER as DEFAULT_SOLVER
from ._fixed_end import TENDON_MODELS as TENDON_MODELS
from ._fixed_end import TRAINED_CHANGES as TRAINED_CHANGES
from ._fixed_end import FECResult as FECResult
from ._fixed_end import elastic_force as elastic_force
from ._fixed_end import fec_vector_field as fec_vector_field
from ._fixed_end import fixed_end_contraction as fixed_end_contraction
from ._fixed_end import muscle_velocity as muscle_velocity
from ._fixed_end import tendon_table as tendon_table
from ._fixed_end import trained_tendon as trained_tendon
