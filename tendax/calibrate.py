"""Calibration: fit tendax parameters to measured curves, with uncertainty.

Public namespace. The generic machinery (`fit`, `multistart`, `fit_batch`,
`covariance`) works with any residual function and params Module; the ready-made
fits (`fit_string`, `fit_tendon`, `fit_mtu`) wrap the models of
`../shared/spec/MODELS.md` §§1-3; `load_curve`/`save_curve` read and write the CSV
data files.
"""

from ._calibrate import FitResult as FitResult
from ._calibrate import default_optimizer as default_optimizer
from ._calibrate import fit as fit
from ._calibrate import fit_batch as fit_batch
from ._calibrate import multistart as multistart
from ._calibrate_covariance import Uncertainty as Uncertainty
from ._calibrate_covariance import covariance as covariance
from ._calibrate_covariance import covariance_from_jacobian as covariance_from_jacobian
from ._calibrate_models import MTUParams as MTUParams
from ._calibrate_models import MTUResiduals as MTUResiduals
from ._calibrate_models import StringResiduals as StringResiduals
from ._calibrate_models import TendonResiduals as TendonResiduals
from ._calibrate_models import fit_mtu as fit_mtu
from ._calibrate_models import fit_string as fit_string
from ._calibrate_models import fit_tendon as fit_tendon
from ._calibrate_models import mtu_data as mtu_data
from ._calibrate_models import string_data as string_data
from ._calibrate_models import tendon_data as tendon_data
from ._calibrate_transforms import DEFAULT_KINDS as DEFAULT_KINDS
from ._calibrate_transforms import to_natural as to_natural
from ._calibrate_transforms import to_unconstrained as to_unconstrained
from ._curves import UNITS as UNITS
from ._curves import Curve as Curve
from ._curves import load_curve as load_curve
from ._curves import save_curve as save_curve
