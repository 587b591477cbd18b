"""Make `gait10dof18musc_walk_q.sto`: the walking window of opensim-core's CMC test.

Source: opensim-core (https://github.com/opensim-org/opensim-core, Apache-2.0),
`Applications/CMC/tests/resources/gait10dof18musc_subject_adjusted_Kinematics_q.sto`
(commit d2a31e282761fe674f6cce12721dc9af591304fa, the last to touch it): the
coordinates of gait10dof18musc walking, ~1 kHz, degrees. Kept: the rows at
t = 0.60, 0.61, ..., 0.90 s (every 10th of the 1 ms grid; 0.6-0.9 s is the window of
`gait10dof18musc_Setup_CMC.xml`), values unchanged. Run as
`python tests/data/make_gait10dof18musc_walk.py <that .sto file>`.
"""

import pathlib
import sys

import numpy as np

from tendax.mtu import read_sto, write_sto

TIMES = np.round(np.arange(0.60, 0.90 + 1e-9, 0.01), 2)


def main(source):
    table = read_sto(source)
    t = np.asarray(table.time)
    rows = [int(np.flatnonzero(np.abs(t - x) < 1e-9)[0]) for x in TIMES]
    out = pathlib.Path(__file__).with_name("gait10dof18musc_walk_q.sto")
    write_sto(out, t[rows], {k: np.asarray(table.data)[rows, i]
                             for i, k in enumerate(table.labels)},
              name="Coordinates", in_degrees=True,
              header={"source": "opensim-core Applications/CMC/tests/resources/"
                                "gait10dof18musc_subject_adjusted_Kinematics_q.sto "
                                "(Apache-2.0), rows t = 0.60:0.01:0.90 s"})
    return out


if __name__ == "__main__":
    print(main(sys.argv[1]))
