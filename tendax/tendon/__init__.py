"""The multiscale collagen-fiber tendon law and its viscoelastic response [M12 §2].

Public namespace (see `../shared/spec/MODELS.md` §2): `TendonParams` and its
presets, the collagen laws, the crimped-fiber averages and apparent modulus
[M12, eq. 3], the stress--strain law, stiffness [M12, eq. 1], force [M12, eq. 10],
the linear bound [M12, eq. 11], force--stiffness curves [M12, Fig. 2], force
tables for use inside other ODEs, and the Kelvin--Voigt load cycle and hysteresis
[M12, Fig. 3].
"""

from ._collagen import ConstantCollagen as ConstantCollagen
from ._collagen import WormLikeChainCollagen as WormLikeChainCollagen
from ._fiber import CrimpAverages as CrimpAverages
from ._fiber import apparent_modulus as apparent_modulus
from ._fiber import arc_length as arc_length
from ._fiber import crimp_averages as crimp_averages
from ._force import TendonTable as TendonTable
from ._force import force_stiffness as force_stiffness
from ._force import force_table as force_table
from ._force import linear_force_table as linear_force_table
from ._stress_strain import StressStrain as StressStrain
from ._stress_strain import TendonParams as TendonParams
from ._stress_strain import force as force
from ._stress_strain import linear_stiffness as linear_stiffness
from ._stress_strain import stiffness as stiffness
from ._stress_strain import stress_strain as stress_strain
from ._viscoelastic import LoadCycle as LoadCycle
from ._viscoelastic import hysteresis as hysteresis
from ._viscoelastic import load_cycle as load_cycle
from ._viscoelastic import running_force as running_force
