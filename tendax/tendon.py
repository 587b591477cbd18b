"""The multiscale collagen-fiber tendon law and its viscoelastic response [M12 §2].

Public namespace (see `../shared/spec/MODELS.md` §2): `TendonParams` and its
presets, the crimped-fiber averages and apparent modulus [M12, eq. 3], the
stress--strain law, the stiffness [M12, eq. 1], force [M12, eq. 10] and the
linear bound [M12, eq. 11].
"""

from ._collagen import ConstantCollagen as ConstantCollagen
from ._collagen import WormLikeChainCollagen as WormLikeChainCollagen
from ._fiber import CrimpAverages as CrimpAverages
from ._fiber import apparent_modulus as apparent_modulus
from ._fiber import arc_length as arc_length
from ._fiber import crimp_averages as crimp_averages
from ._tendon import StressStrain as StressStrain
from ._tendon import TendonParams as TendonParams
from ._tendon import force as force
from ._tendon import linear_stiffness as linear_stiffness
from ._tendon import stiffness as stiffness
from ._tendon import stress_strain as stress_strain
