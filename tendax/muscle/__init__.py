"""Muscle models: the [M12 §3.2] Hill muscle, DeGroote–Fregly 2016 [DeGroote 2016],
Thelen 2003 [T03] and Millard 2012 [Millard 2013] as OpenSim implements them.

The Hill muscle: parameters, force functions, commands, activation. DeGroote–Fregly:
`DeGrooteParams` and its curves under `degroote_*` names; Thelen: `ThelenParams` and
`thelen_*`; Millard: `MillardParams`, its quintic Bézier curves (`BezierCurve`,
`millard_*_curve`). Each is an `AbstractMuscle`, the interface the muscle-tendon unit
calls; `tendax.mtu.from_osim` reads a muscle and its tendon from an OpenSim model file.

Public namespace; see `docs/muscle.md`.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._activation import Command as Command
from ._activation import Pulse as Pulse
from ._activation import Ramp as Ramp
from ._activation import Samples as Samples
from ._activation import activation as activation
from ._activation import activation_rate as activation_rate
from ._activation import tetanus as tetanus
from ._activation import twitch as twitch
from ._bezier import BezierCurve as BezierCurve
from ._bezier import corner_control_points as corner_control_points
from ._bezier import millard_active_force_length_curve as millard_active_force_length_curve
from ._bezier import millard_fiber_force_length_curve as millard_fiber_force_length_curve
from ._bezier import millard_force_velocity_curve as millard_force_velocity_curve
from ._bezier import millard_force_velocity_inverse_curve as millard_force_velocity_inverse_curve
from ._bezier import millard_tendon_force_length_curve as millard_tendon_force_length_curve
from ._degroote import DeGrooteParams as DeGrooteParams
from ._degroote import degroote_activation_rate as degroote_activation_rate
from ._degroote import degroote_active_force_length as degroote_active_force_length
from ._degroote import degroote_force_velocity as degroote_force_velocity
from ._degroote import degroote_force_velocity_inverse as degroote_force_velocity_inverse
from ._degroote import degroote_force_velocity_slope as degroote_force_velocity_slope
from ._degroote import degroote_passive_force_length as degroote_passive_force_length
from ._degroote import degroote_tendon_force_length as degroote_tendon_force_length
from ._degroote import degroote_tendon_force_length_slope as degroote_tendon_force_length_slope
from ._hill import contractile_force as contractile_force
from ._hill import damper_force as damper_force
from ._hill import force_length as force_length
from ._hill import force_velocity as force_velocity
from ._hill import force_velocity_slope as force_velocity_slope
from ._hill import muscle_force as muscle_force
from ._hill import passive_force as passive_force
from ._interface import AbstractFixedWidthMuscle as AbstractFixedWidthMuscle
from ._interface import AbstractMuscle as AbstractMuscle
from ._millard import MillardParams as MillardParams
from ._millard import millard_activation_rate as millard_activation_rate
from ._params import MuscleParams as MuscleParams
from ._thelen import ThelenParams as ThelenParams
from ._thelen import thelen_activation_rate as thelen_activation_rate
from ._thelen import thelen_active_force_length as thelen_active_force_length
from ._thelen import thelen_force_velocity as thelen_force_velocity
from ._thelen import thelen_force_velocity_inverse as thelen_force_velocity_inverse
from ._thelen import thelen_force_velocity_slope as thelen_force_velocity_slope
from ._thelen import thelen_passive_force_length as thelen_passive_force_length
from ._thelen import thelen_tendon_constants as thelen_tendon_constants
from ._thelen import thelen_tendon_force_length as thelen_tendon_force_length
from ._thelen import thelen_tendon_force_length_slope as thelen_tendon_force_length_slope
from ._thelen import thelen_velocity_scale as thelen_velocity_scale


def __getattr__(name):
    # `from_osim` returns a muscle *and* its tendon (a `tendax.mtu.MuscleTendonUnit`), so it
    # lives in `tendax.mtu`; the old names still work, loaded on first use (importing
    # `tendax.muscle` does not import the unit) and with a warning naming the new home.
    if name in ("from_osim", "OSIM_MUSCLES"):
        import warnings

        from ..mtu import _osim

        warnings.warn(f"tendax.muscle.{name} moved to tendax.mtu.{name}; import it from "
                      "there.", DeprecationWarning, stacklevel=2)
        return getattr(_osim, name)
    if name == "solve_velocity":
        raise AttributeError("tendax.muscle.solve_velocity (the [M12] muscle's own velocity "
                             "root) is gone since tendax 0.4: every muscle's fiber velocity "
                             "is tendax.mtu.fiber_velocity_root(A, G, c, muscle).")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
