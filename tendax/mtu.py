"""The muscle-tendon unit in fixed-end contraction [M12 §3.3, eqs. 19-22].

Public namespace; see `../shared/spec/MODELS.md` §3. The tendon force tables are
`tendax.tendon.TendonTable`s (`tendax.tendon.force_table`, `linear_force_table`);
the linear stiffness [M12, eq. 11] is `tendax.tendon.linear_stiffness`.
"""

from ._activation import Ramp as Ramp
from ._activation import Samples as Samples
from ._activation import tetanus as tetanus
from ._activation import twitch as twitch
from ._mtu import DEFAULT_SOLVER as DEFAULT_SOLVER
from ._mtu import TENDON_MODELS as TENDON_MODELS
from ._mtu import TRAINED_CHANGES as TRAINED_CHANGES
from ._mtu import FECResult as FECResult
from ._mtu import elastic_force as elastic_force
from ._mtu import fec_vector_field as fec_vector_field
from ._mtu import fixed_end_contraction as fixed_end_contraction
from ._mtu import muscle_velocity as muscle_velocity
from ._mtu import tendon_table as tendon_table
from ._mtu import trained_tendon as trained_tendon
from ._mtu_plots import plot_fec as plot_fec
from ._mtu_plots import plot_muscle_curves as plot_muscle_curves
from ._mtu_plots import plot_tendon_tables as plot_tendon_tables
from ._muscle import solve_velocity as solve_velocity
