"""Dynamical-systems analysis for any vector field: Poincaré sections, phase portraits,
Lyapunov spectra, rotation numbers.

See `docs/string.md#poincare-sections` ([P14] Poincaré sections).
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._lyapunov import LyapunovSpectrum as LyapunovSpectrum
from ._lyapunov import lyapunov_spectrum as lyapunov_spectrum
from ._poincare import PhasePortrait as PhasePortrait
from ._poincare import PoincareSection as PoincareSection
from ._poincare import count_distinct as count_distinct
from ._poincare import poincare_section as poincare_section
from ._poincare import section_spread as section_spread
from ._poincare import section_times as section_times
from ._rotation import frequency_ratio as frequency_ratio
from ._rotation import locked_period as locked_period
from ._rotation import rotation_number as rotation_number
from ._rotation import spectral_peak as spectral_peak
