"""Calibration: fit tendax parameters to measured curves, with uncertainty.

Public namespace. The generic machinery (`fit`, `multistart`, `fit_batch`,
`covariance`) works with any residual function and params Module; the ready-made
fits (`fit_string`, `fit_tendon`, `fit_mtu`) wrap the models of `docs/string.md`,
`docs/tendon.md` and `docs/mtu.md`, and `fit_failure` (`DamageResiduals`) the fibril
failure law of the damaged tendon on a curve to rupture; `load_curve`/`save_curve` read
and write the CSV data files.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from .._internal._csv import UNITS as UNITS
from .._internal._csv import Curve as Curve
from .._internal._csv import load_curve as load_curve
from .._internal._csv import save_curve as save_curve
from ._covariance import Uncertainty as Uncertainty
from ._covariance import covariance as covariance
from ._covariance import covariance_from_jacobian as covariance_from_jacobian
from ._damage_fit import FAILURE_FREE as FAILURE_FREE
from ._damage_fit import DamagedTendon as DamagedTendon
from ._damage_fit import DamageResiduals as DamageResiduals
from ._damage_fit import damage_data as damage_data
from ._damage_fit import fit_failure as fit_failure
from ._fit import STOP_REASONS as STOP_REASONS
from ._fit import FitResult as FitResult
from ._fit import default_optimizer as default_optimizer
from ._fit import fit as fit
from ._models import MTUParams as MTUParams
from ._models import MTUResiduals as MTUResiduals
from ._models import StringResiduals as StringResiduals
from ._models import TendonResiduals as TendonResiduals
from ._models import fit_mtu as fit_mtu
from ._models import fit_string as fit_string
from ._models import fit_tendon as fit_tendon
from ._models import mtu_data as mtu_data
from ._models import string_data as string_data
from ._models import tendon_data as tendon_data
from ._multistart import available_cores as available_cores
from ._multistart import fit_batch as fit_batch
from ._multistart import multistart as multistart
from ._multistart import start_design as start_design
from ._multistart import unit_design as unit_design
from ._posterior import Posterior as Posterior
from ._posterior import sample_posterior as sample_posterior
from ._profile import Profile as Profile
from ._profile import ProfileResult as ProfileResult
from ._profile import profile as profile
from ._residuals import AbstractRecordResiduals as AbstractRecordResiduals
from ._residuals import AbstractResiduals as AbstractResiduals
from ._residuals import AbstractShootingResiduals as AbstractShootingResiduals
from ._residuals import FunctionResiduals as FunctionResiduals
from ._transforms import KIND_OF_DOMAIN as KIND_OF_DOMAIN
from ._transforms import field_kind as field_kind
from ._transforms import to_natural as to_natural
from ._transforms import to_unconstrained as to_unconstrained
from ._verdict import Verdict as Verdict
from ._verdict import fit_verdict as fit_verdict
from ._verdict import runs_test as runs_test


def __getattr__(name):
    if name == "DEFAULT_KINDS":
        raise AttributeError(
            "tendax.calibrate.DEFAULT_KINDS was removed: the kind of a free field now "
            "follows from the domain its parameter class declares; see "
            "tendax.calibrate.field_kind(params, name) and KIND_OF_DOMAIN."
        )
    raise AttributeError(f"module 'tendax.calibrate' has no attribute {name!r}")
