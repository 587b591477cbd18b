"""`tendax tendon ...` subcommands: the multiscale tendon law's curves [M12 §2] and its
fibril damage to rupture (`failure`)."""

from __future__ import annotations

import argparse
import functools

from .._internal._presets import PRESETS as _PRESETS


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax tendon curves` and `tendax tendon failure`."""
    tendon = sub.add_parser("tendon", help="multiscale collagen-fiber tendon law [M12]",
                            description="The multiscale collagen-fibre tendon law of [M12 §2].")
    actions = tendon.add_subparsers(dest="action", required=True)
    cv = actions.add_parser(
        "curves",
        help="stress-strain, force-stiffness [M12 Fig. 2], hysteresis [Fig. 3], slides",
        description="Curves of the multiscale tendon law: stress-strain with its toe, "
                    "heel and linear regions, force-stiffness [M12 Fig. 2], the "
                    "Kelvin-Voigt hysteresis [M12 Fig. 3], the slides' microstructure "
                    "comparisons and training; writes curves.npz, summary.json and PNGs.",
    )
    cv.add_argument("--preset", default="cat_soleus",
                    choices=("cat_soleus", "human_patellar", "slides_tendon"),
                    help="reference tendon (TendonParams preset)")
    cv.add_argument("--out", default="tendax-out/tendon",
                    help="output directory (curves.npz, summary.json, PNGs)")
    cv.add_argument("--no-figures", action="store_true", help="only write curves.npz")
    cv.set_defaults(func=run_curves)
    _add_failure(actions)


def run_curves(args: argparse.Namespace) -> int:
    """Compute the curves, save `curves.npz`, `summary.json` and the PNGs.

    `curves.npz` holds the arrays of `tendax.tendon.figure_curves` (names in its
    docstring).
    """
    import json
    import pathlib

    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from ..tendon import figure_curves

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = figure_curves(args.preset)
    np.savez(out / "curves.npz", **data)
    summary = {
        "preset": args.preset,
        "k_lin_N_per_mm": float(data["k_lin"][0]) / 1e3,
        "initial_over_linear": float(
            data["E_t"][0, np.argmin(np.abs(data["eps"]))] / data["E_t"][0, -1]),
        "toe_end": data["toe_end"], "heel_end": data["heel_end"],
        "hysteresis_at_eta_t": data["loop_hysteresis"], "eta_t": data["loop_eta"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    written = [out / "curves.npz", out / "summary.json"]
    if not args.no_figures:
        from ._figures import use_file_backend

        use_file_backend()
        from ..plot import write_tendon_figures

        written += write_tendon_figures(data, out)
    for path in written:
        print(path)
    return 0


PRESETS = _PRESETS["tendon"]
FAILURES = ("weibull", "gaussian", "patellar-anterior", "patellar-posterior")
GRADIENT_FIELDS = {"V_f": "N", "r_a": "N", "L_o": "N/m", "r_f": "N/m", "E_hat": "N/Pa"}
"""The fields of the rupture force's gradient in `failure_summary.json`, with the unit of
`dF/d field` (N per unit of the field: V_f and r_a are dimensionless, L_o and r_f in m,
E_hat in Pa)."""


def _number(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def failure_strain(text: str) -> float:
    """argparse `type` of a failure strain: a fraction in (0, 1) (not percent)."""
    value = _number(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(
            f"must be a strain fraction in (0, 1), got {text!r} (0.045 is 4.5 %, not percent)")
    return value


def positive(text: str) -> float:
    """argparse `type` of a Weibull modulus or a Gaussian width: finite and > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def open_fraction(text: str) -> float:
    """argparse `type` of `--fraction`: the fraction of fibrils broken, in (0, 1)."""
    value = _number(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(
            f"the fraction of fibrils broken must lie in (0, 1), got {text!r} (0.5: half)")
    return value


def cycle_strains(text: str):
    """argparse `type` of `--cycle`: comma-separated tissue strains (fractions), the
    turning points of a path that starts at 0; `none` (or empty) for no cycle."""
    if text.strip().lower() in ("", "none"):
        return ()
    values = tuple(_number(item) for item in text.split(",") if item.strip())
    if any(not -0.2 <= v < 1 for v in values):
        raise argparse.ArgumentTypeError(
            f"strains are fractions in [-0.2, 1) (0.065 is 6.5 %), got {text!r}")
    if not values or max(values) <= 0:
        raise argparse.ArgumentTypeError(f"the cycle needs a strain > 0, got {text!r}")
    return values


def _add_failure(actions) -> None:
    from ._args import TOLERANCE_HELP

    f = actions.add_parser(
        "failure",
        help="fibril damage, yield and rupture: stress and damage to rupture, a reload, "
             "the rupture force and its gradient",
        description="Fibril damage of the multiscale tendon law (docs/tendon.md, 'Damage, "
                    "yield and rupture'): stress and damage D on the virgin loading path to "
                    "complete rupture, a load-unload-reload path (--cycle), the rupture point "
                    "where D reaches --fraction, and the gradient of the rupture force with "
                    "respect to V_f, r_a, L_o, r_f and E_hat (jax.grad); writes "
                    "failure_curve.npz (or .csv), failure_summary.json and failure.png.",
    )
    f.add_argument("--preset", default=None, choices=PRESETS,
                   help="reference tendon (TendonParams preset; default human_patellar, or "
                        "the fascicle's own tendon with --failure patellar-*)")
    f.add_argument("--failure", default="weibull", choices=FAILURES,
                   help="fibril failure-strain distribution: WeibullFailure, GaussianFailure, "
                        "or a human patellar fascicle calibrated to Haraldsson et al. 2005 "
                        "(patellar_fascicle: its own tendon and Weibull distribution)")
    f.add_argument("--scale", type=failure_strain, default=None,
                   help="Weibull scale, the collagen strain at which 63 %% of the fibrils "
                        "have failed (-, a fraction; default 0.045 = 4.5 %%)")
    f.add_argument("--shape", type=positive, default=None,
                   help="Weibull modulus k (-), the larger the narrower (default 6)")
    f.add_argument("--mean", type=failure_strain, default=None,
                   help="Gaussian mean failure strain (-, a fraction; default 0.042 = 4.2 %%)")
    f.add_argument("--std", type=positive, default=None,
                   help="Gaussian standard deviation of the failure strain (-, a fraction; "
                        "default 0.008 = 0.8 %%)")
    f.add_argument("--fraction", type=open_fraction, default=0.5,
                   help="fraction of fibrils broken at the rupture point (-, in (0, 1))")
    f.add_argument("--cycle", type=cycle_strains, default="0.065,0,0.1",
                   help="turning points of a load-unload-reload path from 0, tissue strains "
                        "as fractions, comma-separated ('none': no cycle)")
    f.add_argument("--points", type=int, default=241,
                   help="strains on the virgin path, from 0 to past complete rupture "
                        "(D = 0.999), and per segment of the cycle")
    f.add_argument("--format", default="npz", choices=("npz", "csv"),
                   help="file format of the curve: failure_curve.npz, or failure_curve.csv "
                        "and failure_cycle.csv")
    f.add_argument("--rtol", type=float, default=1e-10, help=TOLERANCE_HELP["rtol"])
    f.add_argument("--atol", type=float, default=1e-12,
                   help="absolute tolerance of the step-size controller (the state: "
                        "sigma_f / E_hat, ln(H / L_o), eps_c, dimensionless)")
    f.add_argument("--out", default="tendax-out/tendon",
                   help="output directory (failure_curve.npz, failure_summary.json, "
                        "failure.png)")
    f.add_argument("--no-figures", action="store_true",
                   help="only write the curve and failure_summary.json")
    f.set_defaults(func=run_failure)


def _tendon_and_failure(args):
    """The `TendonParams` and failure distribution of the options; `ValueError` naming
    the option for a combination that does not fit."""
    from ..tendon import GaussianFailure, TendonParams, WeibullFailure, patellar_fascicle

    given = {name: getattr(args, name) for name in ("scale", "shape", "mean", "std")
             if getattr(args, name) is not None}
    own = {"weibull": ("scale", "shape"), "gaussian": ("mean", "std")}.get(args.failure, ())
    for name in given:
        if name not in own:
            raise ValueError(f"--{name} does not apply to --failure {args.failure} (it takes "
                             f"{', '.join('--' + n for n in own) or 'no parameters'}).")
    if args.failure.startswith("patellar-"):
        if args.preset is not None:
            raise ValueError(f"--preset does not apply to --failure {args.failure}: the "
                             "fascicle has its own tendon (human_patellar with its E_hat).")
        params, failure = patellar_fascicle(args.failure.removeprefix("patellar-"))
        return "human_patellar", params, failure
    preset = args.preset or "human_patellar"
    params = getattr(TendonParams, preset)()
    cls = WeibullFailure if args.failure == "weibull" else GaussianFailure
    return preset, params, cls(**given)


def _cycle_path(turns, points: int):
    """Strain samples through `0, *turns` (linear between them, `points` per segment)
    and their times (s), one second per segment."""
    import numpy as np

    knots = np.concatenate([[0.0], np.asarray(turns, dtype=float)])
    t_knots = np.arange(knots.size, dtype=float)
    ts = np.linspace(0.0, t_knots[-1], (knots.size - 1) * (points - 1) + 1)
    return ts, np.interp(ts, t_knots, knots)


@functools.cache
def _gradient_program():
    """The jitted `jax.grad` of the rupture force with respect to `GRADIENT_FIELDS`
    (built once per process; the tendon, failure and fraction are arguments)."""
    import equinox as eqx
    import jax

    from ..tendon import rupture_force

    names = tuple(GRADIENT_FIELDS)

    def force(x, params, failure, fraction, rtol, atol):
        p = eqx.tree_at(lambda q: tuple(getattr(q, n) for n in names), params,
                        tuple(x[n] for n in names))
        return rupture_force(p, failure, fraction, rtol=rtol, atol=atol, throw=False)

    return eqx.filter_jit(jax.grad(force))


def _rupture_gradient(params, failure, fraction, tol):
    """`jax.grad` of the rupture force (N) with respect to `GRADIENT_FIELDS`, in their
    order. Jitted with `throw=False` (a callback-free program, so the persistent
    compilation cache keeps it); a failed solve shows as a non-finite entry and raises.
    """
    import math

    import jax
    import jax.numpy as jnp

    from .._internal._batching import floats_as_arrays

    x = {n: jnp.asarray(getattr(params, n), dtype=float) for n in GRADIENT_FIELDS}
    grad = jax.device_get(_gradient_program()(
        x, floats_as_arrays(params), floats_as_arrays(failure), jnp.asarray(fraction),
        float(tol["rtol"]), float(tol["atol"])))
    out = {n: float(grad[n]) for n in GRADIENT_FIELDS}
    if not all(math.isfinite(v) for v in out.values()):
        raise ValueError(f"the gradient of the rupture force is not finite ({out}); "
                         "loosen --rtol/--atol or check the tendon's parameters.")
    return out


def run_failure(args: argparse.Namespace) -> int:
    """Damage to rupture of one tendon: write the curve, `failure_summary.json` and
    `failure.png` under `--out`.

    `failure_curve.npz` holds the virgin path (`eps` (-), `sigma_t`, `sigma_f`, `E_t`
    (Pa), `damage`, `collagen_strain` (-)), the cycle (`cycle_ts` (s), `cycle_eps`,
    `cycle_eps_max`, `cycle_damage` (-), `cycle_sigma_t`, `cycle_stress` (Pa); empty
    without a cycle) and the rupture point (`rupture_strain` (-), `rupture_stress` (Pa),
    `rupture_force` (N), `fraction` (-)); with `--format csv` the two paths are
    `failure_curve.csv` and `failure_cycle.csv` (SI units in the header).
    """
    import json
    import pathlib

    import numpy as np

    from ..tendon import damage_curve, damage_cycle, rupture_force, rupture_strain

    if args.points < 3:
        raise ValueError(f"--points must be at least 3, got {args.points}.")
    for name in ("rtol", "atol"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name} must be > 0, got {getattr(args, name)!r}.")
    preset, params, failure = _tendon_and_failure(args)
    tol = dict(rtol=args.rtol, atol=args.atol)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    # The virgin path, from 0 to past complete rupture (D = 0.999).
    complete = float(rupture_strain(params, failure, 0.999, **tol))
    eps = np.linspace(0.0, 1.15 * complete, args.points)
    curve = damage_curve(params, failure, eps, **tol)
    r_eps = float(rupture_strain(params, failure, args.fraction, **tol))
    r_force = float(rupture_force(params, failure, args.fraction, **tol))
    r_stress = r_force / float(params.A_t)
    data = {name: np.asarray(getattr(curve, name)) for name in
            ("eps", "sigma_t", "sigma_f", "E_t", "damage", "collagen_strain")}
    fields = ("ts", "eps", "eps_max", "damage", "sigma_t", "stress")
    cycle = None
    if args.cycle:
        ts, path = _cycle_path(args.cycle, args.points)
        cycle = damage_cycle(params, failure, path, ts, **tol)
        data.update({f"cycle_{n}": np.asarray(getattr(cycle, n)) for n in fields})
    else:
        data.update({f"cycle_{n}": np.zeros(0) for n in fields})
    data.update(rupture_strain=np.asarray(r_eps), rupture_stress=np.asarray(r_stress),
                rupture_force=np.asarray(r_force), fraction=np.asarray(args.fraction))
    if args.format == "npz":
        written = [out / "failure_curve.npz"]
        np.savez(written[0], **data)
    else:
        written = [out / "failure_curve.csv", out / "failure_cycle.csv"]
        np.savetxt(written[0], np.column_stack([data[n] for n in
                   ("eps", "sigma_t", "sigma_f", "E_t", "damage", "collagen_strain")]),
                   delimiter=",", comments="",
                   header="eps,sigma_t_Pa,sigma_f_Pa,E_t_Pa,damage,collagen_strain")
        np.savetxt(written[1], np.column_stack([data[f"cycle_{n}"] for n in fields]),
                   delimiter=",", comments="", header="t_s,eps,eps_max,damage,sigma_t_Pa,"
                                                      "stress_Pa")

    k = int(np.argmax(data["sigma_t"]))
    gradient = _rupture_gradient(params, failure, args.fraction, tol)
    summary = {
        "preset": preset,
        "failure": {"distribution": type(failure).__name__, "option": args.failure,
                    **_scalar_fields(failure)},
        "fraction": args.fraction,
        "rupture_strain": r_eps,
        "rupture_force_N": r_force,
        "rupture_stress_Pa": r_stress,
        "peak_stress_Pa": float(data["sigma_t"][k]),
        "peak_strain": float(data["eps"][k]),
        "complete_rupture_strain": complete,
        "rupture_force_gradient": gradient,
        "rupture_force_gradient_units": dict(GRADIENT_FIELDS),
        "units": {"rupture_strain": "-", "peak_strain": "-", "complete_rupture_strain": "-",
                  "fraction": "-", "failure strains": "-", "peak_stress_Pa": "Pa",
                  "rupture_force_N": "N", "rupture_stress_Pa": "Pa"},
        "notes": "peak stress and its strain: the largest sample of the virgin path "
                 "(--points strains); complete rupture: D = 0.999; gradient by jax.grad "
                 "of rupture_force (reverse mode through the solve)",
    }
    (out / "failure_summary.json").write_text(json.dumps(summary, indent=2))
    written.append(out / "failure_summary.json")
    if not args.no_figures:
        from ._figures import close, use_file_backend

        use_file_backend()
        from ..plot import plot_damage

        fig = plot_damage(curve, cycle, rupture=(r_eps, r_stress), fraction=args.fraction,
                          path=out / "failure.png")
        close(fig)
        written.append(out / "failure.png")
    for path in written:
        print(path)
    return 0


def _scalar_fields(module) -> dict:
    """The scalar numeric fields of a parameter Module (its distribution's parameters)."""
    import dataclasses

    import jax
    import numpy as np

    values = {f.name: getattr(module, f.name) for f in dataclasses.fields(module)}
    return {n: float(v) for n, v in values.items()
            if isinstance(v, (int, float, np.ndarray, np.generic, jax.Array))
            and not isinstance(v, bool) and np.ndim(v) == 0}
