"""Make `tendax/examples/gait10dof18musc_walk_Length.sto`: every muscle's MTU length along
the walking window `gait10dof18musc_walk_q.sto` (here), as OpenSim 4.6's geometry gives it.

OpenSim poses `tendax.examples.path("gait10dof18musc.osim")` at each of the 31 rows (all ten
coordinates, degrees to radians for the rotational ones), `realizePosition`, and records
each muscle's `getLength` (what a MuscleAnalysis `*_Length.sto` holds: one column per
muscle, metres). Times from the window's start (0.60 s of the motion: 0-0.30 s), as
`simulate_contraction` starts at t = 0. Needs opensim (pip). Run as
`python tests/data/make_gait10dof18musc_walk_lengths.py`.
"""

import pathlib

import numpy as np
import opensim as osim

import tendax.examples
from tendax.mtu import read_sto, write_sto

HERE = pathlib.Path(__file__).resolve().parent
OUT = pathlib.Path(tendax.examples.__file__).with_name("gait10dof18musc_walk_Length.sto")


def main():
    osim.Logger.setLevelString("Error")
    osim.Logger.removeFileSink()
    model = osim.Model(str(tendax.examples.path("gait10dof18musc.osim")))
    state = model.initSystem()
    table = read_sto(HERE / "gait10dof18musc_walk_q.sto")
    coords, muscles = model.getCoordinateSet(), model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    out = np.empty((len(names), table.time.size))
    for k in range(table.time.size):
        for j, label in enumerate(table.labels):
            q = float(table.data[k, j])
            c = coords.get(label)
            c.setValue(state, np.deg2rad(q) if c.getMotionType() == 1 else q, False)
        model.realizePosition(state)
        for i in range(len(names)):
            out[i, k] = muscles.get(i).getLength(state)
    times = np.asarray(table.time) - table.time[0]
    write_sto(OUT, times, dict(zip(names, out, strict=True)), name="Length",
              header={"source": "OpenSim 4.6 getLength of gait10dof18musc posed along "
                                "tests/data/gait10dof18musc_walk_q.sto (opensim-core CMC "
                                "walking window, Apache-2.0), t - 0.60 s; made by "
                                "tests/data/make_gait10dof18musc_walk_lengths.py"})
    return OUT


if __name__ == "__main__":
    print(main())
