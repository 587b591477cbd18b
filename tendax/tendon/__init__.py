"""The multiscale collagen-fiber tendon law and its viscoelastic response [M12 §2].

Public namespace (see `docs/tendon.md`): `TendonParams` and its
presets, the collagen laws (`AbstractCollagen`), the crimped-fiber averages and apparent modulus
[M12, eq. 3], the stress--strain law, stiffness [M12, eq. 1], force [M12, eq. 10],
the linear bound [M12, eq. 11], force--stiffness curves [M12, Fig. 2], force
tables for use inside other ODEs, the Kelvin--Voigt load cycle and hysteresis
[M12, Fig. 3], the trained tendon [M12 §2.3] and the curves of the tendon figures
(`figure_curves`, drawn by `tendax.plot`); fibril damage, yield and rupture: the
failure distributions `WeibullFailure`, `GaussianFailure` (`AbstractFibrilFailure`),
fibrils that yield before they rupture `YieldingFailure`, the
damaged law on its loading path `damage_curve` (`DamageCurve`), a strain history with
the running maximum as its state `damage_cycle` (`DamageCycle`), a force history
(quasi-static) `damage_force_cycle` (`ForceCycle`), and the strain and
force at which a fraction of the fibrils has broken, `rupture_strain`, `rupture_force`;
`patellar_fascicle`, human patellar fascicles calibrated to Haraldsson et al. (2005);
pathology presets next to the trained tendon: `PATHOLOGY_CHANGES`, `pathological_tendon`,
`tendon_conditions` (cross-link loss, low collagen, crimp loss).
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._collagen import AbstractCollagen as AbstractCollagen
from ._collagen import ConstantCollagen as ConstantCollagen
from ._collagen import WormLikeChainCollagen as WormLikeChainCollagen
from ._damage import DamageCurve as DamageCurve
from ._damage import DamageCycle as DamageCycle
from ._damage import damage_curve as damage_curve
from ._damage import damage_cycle as damage_cycle
from ._damage import rupture_force as rupture_force
from ._damage import rupture_strain as rupture_strain
from ._failure import AbstractFibrilFailure as AbstractFibrilFailure
from ._failure import GaussianFailure as GaussianFailure
from ._failure import WeibullFailure as WeibullFailure
from ._failure import patellar_fascicle as patellar_fascicle
from ._fiber import CrimpAverages as CrimpAverages
from ._fiber import apparent_modulus as apparent_modulus
from ._fiber import arc_length as arc_length
from ._fiber import crimp_averages as crimp_averages
from ._figures import figure_curves as figure_curves
from ._figures import figure_parameter_sets as figure_parameter_sets
from ._figures import stack_params as stack_params
from ._force import TendonTable as TendonTable
from ._force import force_stiffness as force_stiffness
from ._force import force_table as force_table
from ._force import linear_force_table as linear_force_table
from ._force_cycle import ForceCycle as ForceCycle
from ._force_cycle import damage_force_cycle as damage_force_cycle
from ._params import TendonParams as TendonParams
from ._pathology import PATHOLOGY_CHANGES as PATHOLOGY_CHANGES
from ._pathology import pathological_tendon as pathological_tendon
from ._pathology import tendon_conditions as tendon_conditions
from ._stress_strain import StressStrain as StressStrain
from ._stress_strain import force as force
from ._stress_strain import linear_modulus as linear_modulus
from ._stress_strain import linear_stiffness as linear_stiffness
from ._stress_strain import stiffness as stiffness
from ._stress_strain import stress_strain as stress_strain
from ._training import TRAINED_CHANGES as TRAINED_CHANGES
from ._training import trained_tendon as trained_tendon
from ._viscoelastic import LoadCycle as LoadCycle
from ._viscoelastic import hysteresis as hysteresis
from ._viscoelastic import load_cycle as load_cycle
from ._viscoelastic import running_force as running_force
from ._yield import YieldingFailure as YieldingFailure
