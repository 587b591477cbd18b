"""The muscle-tendon unit: one model; the [M12 §3.3] fixed-end contraction is a configuration.

Public namespace; see `docs/mtu.md`. The unit (`simulate_contraction`, its core
`solve_contraction`) puts any muscle model (a `tendax.muscle.AbstractMuscle`:
`MuscleParams`, `DeGrooteParams`, `ThelenParams`, `MillardParams`) in series with any
tendon law (an `AbstractTendonLaw`: `DeGrooteTendon`, `ThelenTendon`, `MillardTendon`,
`CollagenTendon`, the damaged `DamagedCollagenTendon`) along a prescribed length.
`fixed_end_contraction` (and its unit,
`fixed_end_unit`) is the [M12] muscle and tendon at a fixed length, started at rest. The
tendon force tables are `tendax.tendon.TendonTable`s (`tendon_table`); the linear
stiffness [M12, eq. 11] is `tendax.tendon.linear_stiffness`; the trained tendon
(`TRAINED_CHANGES`, `trained_tendon`) is re-exported from `tendax.tendon`. The figures
(`plot_fec`, `plot_contraction`, `plot_muscle_curves`, `plot_tendon_tables`) are in
`tendax.plot`.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from .._internal._sto import StoTable as StoTable
from .._internal._sto import read_sto as read_sto
from .._internal._sto import write_sto as write_sto
from ..muscle import Ramp as Ramp
from ..muscle import Samples as Samples
from ..muscle import tetanus as tetanus
from ..muscle import twitch as twitch
from ..tendon import TRAINED_CHANGES as TRAINED_CHANGES
from ..tendon import trained_tendon as trained_tendon
from ._collagen_swap import MICROSTRUCTURE as MICROSTRUCTURE
from ._collagen_swap import peak_force_gradients as peak_force_gradients
from ._collagen_swap import with_collagen_tendons as with_collagen_tendons
from ._contraction import DEFAULT_SOLVER as DEFAULT_SOLVER
from ._contraction import INITIAL_STATES as INITIAL_STATES
from ._contraction import MUSCLE_MODELS as MUSCLE_MODELS
from ._contraction import ContractionResult as ContractionResult
from ._contraction import MuscleTendonUnit as MuscleTendonUnit
from ._contraction import contraction_vector_field as contraction_vector_field
from ._contraction import fiber_velocity_root as fiber_velocity_root
from ._contraction import initial_fiber_length as initial_fiber_length
from ._contraction import initial_state as initial_state
from ._contraction import simulate_contraction as simulate_contraction
from ._contraction import solve_contraction as solve_contraction
from ._damaged_tendon import DamagedCollagenTendon as DamagedCollagenTendon
from ._damaged_tendon import TabulatedDamagedTendon as TabulatedDamagedTendon
from ._fixed_end import fixed_end_contraction as fixed_end_contraction
from ._fixed_end import fixed_end_unit as fixed_end_unit
from ._osim import OSIM_MUSCLES as OSIM_MUSCLES
from ._osim import OsimMuscles as OsimMuscles
from ._osim import from_osim as from_osim
from ._params import MTUParams as MTUParams
from ._paths import FixedLength as FixedLength
from ._paths import Isokinetic as Isokinetic
from ._paths import LengthPath as LengthPath
from ._paths import SampledLength as SampledLength
from ._paths import Sinusoid as Sinusoid
from ._paths import SplineLength as SplineLength
from ._paths import excitation_from_csv as excitation_from_csv
from ._tendons import TENDON_MODELS as TENDON_MODELS
from ._tendons import AbstractTendonLaw as AbstractTendonLaw
from ._tendons import CollagenTendon as CollagenTendon
from ._tendons import DeGrooteTendon as DeGrooteTendon
from ._tendons import MillardTendon as MillardTendon
from ._tendons import TabulatedTendon as TabulatedTendon
from ._tendons import ThelenTendon as ThelenTendon
from ._tendons import elastic_force as elastic_force
from ._tendons import tendon_table as tendon_table

_MOVED = {"plot_fec": "tendax.plot.plot_fec",
          "plot_muscle_curves": "tendax.plot.plot_muscle_curves",
          "plot_tendon_tables": "tendax.plot.plot_tendon_tables"}


# The fixed-end contraction's own solve, vector field and result type (tendax <= 0.3)
# became the general unit's: say where each went.
_MERGED = {
    "FECResult": "tendax.mtu.ContractionResult (fields: force -> tendon_force, "
                 "muscle_length -> fiber_length, muscle_velocity -> fiber_velocity, "
                 "n_a -> activation, n_e -> state[..., 1], tendon_elongation -> "
                 "tendon_length - x_o)",
    "solve": "tendax.mtu.solve_contraction(*tendax.mtu.fixed_end_unit(params, "
             "tendon_model), ts, t1, initial='slack_tendon')",
    "fec_vector_field": "tendax.mtu.contraction_vector_field",
    "muscle_velocity": "tendax.mtu.fiber_velocity_root",
    "solve_velocity": "tendax.mtu.fiber_velocity_root",
}


def __getattr__(name):
    if name in _MERGED:
        raise AttributeError(
            f"tendax.mtu.{name} was the fixed-end contraction's own copy; since tendax "
            f"0.4 the fixed-end contraction is a configuration of the general unit: use "
            f"{_MERGED[name]}. See CHANGELOG.md."
        )
    if name in _MOVED:
        raise AttributeError(
            f"tendax.mtu.{name} moved to {_MOVED[name]} (the model packages do not import "
            "matplotlib)."
        )
    raise AttributeError(f"module 'tendax.mtu' has no attribute {name!r}")
