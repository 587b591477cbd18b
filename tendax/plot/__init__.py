"""Figures of every model: the layer above the models, used by the command line and notebooks.

Every `plot_*` function returns its matplotlib `Figure` and saves it as a PNG when
given a path; the `write_*` functions save a whole set of figures to a folder and
close them. Titles read as captions and axes carry units. matplotlib is imported
only inside the functions (so `import tendax` never loads it), no function chooses
a backend (a notebook keeps its own; the command line selects Agg itself), and none
changes `matplotlib.rcParams`: sizes are relative, so the user's style applies.
`tests/test_figures_layout.py` checks labels, overlapping text and offset text.

- String model [P14] (the dict of `tendax.string.load_sweep`, or `sweep_data` of a
  `tendax.string.sweep` result): `plot_low_frequency` (Fig. 2), `plot_surface`
  (Figs. 3-4), `plot_beating` (Fig. 5), `plot_quadrature` (Fig. 6), `plot_phase`
  (Figs. 7-8), `plot_poincare` (Figs. 9-10) and `poincare_spreads` (its numbers),
  `write_sweep_figures`;
  `plot_lyapunov_sweep` (the dict of `tendax.string.lyapunov_sweep`).
- Tendon [M12 §2] (the dict of `tendax.tendon.figure_curves`): `plot_stress_strain`,
  `plot_force_stiffness` (Fig. 2), `plot_hysteresis` (Fig. 3), `plot_slides`,
  `plot_training`, `write_tendon_figures`; fibril damage to rupture: `plot_damage`
  (a `DamageCurve`, a `DamageCycle`).
- Muscle-tendon unit [M12 §3-4]: `plot_fec`, `plot_muscle_curves`,
  `plot_tendon_tables`.
- Calibration uncertainty: `plot_corner` (a `tendax.calibrate.Posterior`, with
  Gauss--Newton and profile overlays), `plot_profile` (a `ProfileResult`).
"""

from ._lyapunov import plot_lyapunov_sweep as plot_lyapunov_sweep
from ._mtu import plot_contraction as plot_contraction
from ._mtu import plot_fec as plot_fec
from ._mtu import plot_muscle_curves as plot_muscle_curves
from ._mtu import plot_tendon_tables as plot_tendon_tables
from ._posterior import plot_corner as plot_corner
from ._posterior import plot_profile as plot_profile
from ._string import plot_beating as plot_beating
from ._string import plot_low_frequency as plot_low_frequency
from ._string import plot_phase as plot_phase
from ._string import plot_poincare as plot_poincare
from ._string import plot_quadrature as plot_quadrature
from ._string import plot_surface as plot_surface
from ._string import poincare_spreads as poincare_spreads
from ._string import sweep_data as sweep_data
from ._string import write_sweep_figures as write_sweep_figures
from ._tendon import plot_damage as plot_damage
from ._tendon import plot_force_stiffness as plot_force_stiffness
from ._tendon import plot_hysteresis as plot_hysteresis
from ._tendon import plot_slides as plot_slides
from ._tendon import plot_stress_strain as plot_stress_strain
from ._tendon import plot_training as plot_training
from ._tendon import write_tendon_figures as write_tendon_figures
