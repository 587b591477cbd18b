"""Small example files the documentation uses, shipped with tendax.

`path(name)` gives the file's location in the installed package, so an example runs as
written from any directory:

- `soleus.osim`: an OpenSim 4.6 model (written by OpenSim's own API, loaded by it) with
  two `DeGrooteFregly2016Muscle`s between the ground and a body on a slider:
  `soleus` (`F_max` 3549 N, `l_opt` 0.044 m, tendon slack length 0.248 m, pennation at
  optimal 0.4363 rad) and `tibialis_anterior` (905 N, 0.098 m, 0.223 m, 0.0873 rad),
  for `tendax.mtu.from_osim`.
- `gait10dof18musc.osim`: opensim-core's planar gait model (Ajay Seth; after Delp et al.
  1990) with 18 `Millard2012EquilibriumMuscle`s, nine per leg (`hamstrings_r`,
  `bifemsh_r`, `glut_max_r`, `iliopsoas_r`, `rect_fem_r`, `vasti_r`, `gastroc_r`,
  `soleus_r`, `tib_ant_r`, then the same `_l`), unmodified but for a header comment
  (source path and commit); Apache-2.0 (and the model's own CC BY 3.0 credit), notice in
  `LICENSE-opensim-models.txt` next to it. Its bone meshes are not shipped (OpenSim
  warns and loads the model without them).
- `gait10dof18musc_walk_Length.sto`: the MTU length of each of its 18 muscles (m, one
  column per muscle, as a MuscleAnalysis `*_Length.sto`) along walking, 0.60-0.90 s of
  the motion at 100 Hz (times from 0): OpenSim 4.6's geometry posed along opensim-core's
  CMC walking window (made by `tests/data/make_gait10dof18musc_walk_lengths.py`), for
  `tendax.mtu.SplineLength.from_sto`.
"""

from __future__ import annotations

import pathlib

_HERE = pathlib.Path(__file__).resolve().parent

FILES = ("soleus.osim", "gait10dof18musc.osim", "gait10dof18musc_walk_Length.sto")
"""The example files."""


def path(name: str) -> pathlib.Path:
    """The path of the example file `name` (one of `FILES`).

    **Raises:** `ValueError` for a name that is not an example file (listing them).
    """
    if name not in FILES:
        raise ValueError(f"no example file {name!r}; tendax ships: {', '.join(FILES)}.")
    return _HERE / name
