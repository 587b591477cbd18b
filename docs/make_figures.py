"""Render the figures of the docs pages into docs/figures/*.png from real solves.

Run from the repository root (about a minute on a 2-core machine):

    python docs/make_figures.py            # every figure
    python docs/make_figures.py string     # only the string-model figures

Each figure is drawn by a public `tendax.plot` function from a public tendax solve, the
same calls `tendax string sweep`, `tendax tendon curves` and `tendax mtu fec` make, and
saved at a modest resolution so that each PNG stays under `MAX_BYTES` (the dpi is
lowered until it does). The pages embed the PNGs that this script wrote and that are
committed; rerun it after a change that moves a curve.
"""

from __future__ import annotations

import io
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import tendax  # noqa: E402
import tendax.plot as tplot  # noqa: E402

OUT = pathlib.Path(__file__).resolve().parent / "figures"
MAX_BYTES = 150_000
DPI = 90


def save(fig, name: str) -> pathlib.Path:
    """Save `fig` as `OUT/name` at the highest dpi <= DPI that keeps it under MAX_BYTES."""
    for dpi in (DPI, 80, 70, 60, 50):
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
        if buf.tell() < MAX_BYTES:
            break
    else:
        raise RuntimeError(f"{name}: {buf.tell()} bytes at dpi 50, over {MAX_BYTES}")
    path = OUT / name
    path.write_bytes(buf.getvalue())
    plt.close(fig)
    print(f"{path.relative_to(OUT.parent.parent)}: {buf.tell() / 1e3:.0f} kB at dpi {dpi}")
    return path


def string_figures() -> None:
    """[P14] sweep: the `tendax string sweep` grid (0.25:3:0.25 Hz plus 1.625, 1.875 Hz),
    30 periods after a 5-period transient, Table 1 parameters."""
    params = tendax.StringParams.human_tendon()
    freqs = np.union1d(np.arange(1, 13) * 0.25, [1.625, 1.875])
    res = tendax.string.sweep(params, freqs, n_periods=30, n_transient=5,
                              samples_per_period=64)
    low = tendax.string.sweep(params, [0.125], n_periods=4, n_transient=0,
                              samples_per_period=256)
    data = tplot.sweep_data(res, params, low=low)
    save(tplot.plot_low_frequency(data), "string_fig02_f0125.png")
    save(tplot.plot_surface(data, component="X2"), "string_fig04_X2_time_frequency.png")
    save(tplot.plot_beating(data), "string_fig05_X2_beating.png")
    save(tplot.plot_phase(data, component="X1"), "string_fig07_phase_X1.png")
    save(tplot.plot_poincare(data, component="X2"), "string_fig10_poincare_X2.png")


def tendon_figures() -> None:
    """[M12 §2] cat soleus tendon law: stress-strain regions and Fig. 2."""
    data = tendax.tendon.figure_curves("cat_soleus")
    save(tplot.plot_stress_strain(data), "tendon_stress_strain.png")
    save(tplot.plot_force_stiffness(data), "tendon_fig2_force_stiffness.png")


def mtu_figures() -> None:
    """[M12 §3.3] cat soleus fixed-end tetanus: linear vs multiscale tendon, and the
    multiscale tendon untrained vs trained."""
    muscle, tendon = tendax.MuscleParams.cat_soleus(), tendax.TendonParams.cat_soleus()
    fec = tendax.mtu.fixed_end_contraction
    runs = {m: fec(muscle, tendon, tendon_model=m, t1=1.0) for m in ("linear", "multiscale")}
    trained = fec(muscle, tendax.tendon.trained_tendon(tendon), tendon_model="multiscale",
                  t1=1.0)
    for label, r in {**runs, "multiscale trained": trained}.items():  # the captions' numbers
        print(f"  {label}: peak {float(r.peak_force()):.1f} N, "
              f"50 % at {1e3 * float(r.time_to_fraction(0.5)):.0f} ms")
    save(tplot.plot_fec({f"{m} tendon": r for m, r in runs.items()}), "mtu_fec_tendons.png")
    save(tplot.plot_fec({"untrained": runs["multiscale"], "trained": trained},
                        title="Fixed-end contraction with the multiscale tendon, untrained "
                              "vs trained [M12 §4.2]"),
         "mtu_fec_training.png")


JOBS = {"string": string_figures, "tendon": tendon_figures, "mtu": mtu_figures}


def main(argv: list[str]) -> None:
    unknown = set(argv) - set(JOBS)
    if unknown:
        raise SystemExit(f"unknown figure group(s) {sorted(unknown)}; choose from {list(JOBS)}")
    OUT.mkdir(exist_ok=True)
    for name in argv or JOBS:
        JOBS[name]()


if __name__ == "__main__":
    main(sys.argv[1:])
