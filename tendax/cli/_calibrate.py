"""`tendax calibrate tendon|string|mtu --data FILE ...`: fit a model to a curve file.

Writes `params.json` (fitted fields, standard errors, correlations, loss, convergence),
`fit.png` (data and fitted model) and `loss.png` (loss per iteration) under `--out`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from .._internal._presets import PRESETS
from ._args import input_file

MODELS = ("tendon", "string", "mtu")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax calibrate <model>`."""
    cal = sub.add_parser("calibrate", help="fit model parameters to a measured curve")
    cal.add_argument("model", choices=MODELS, help="which model to fit")
    cal.add_argument("--data", required=True, type=input_file,
                     help="CSV with units in the header: strain,stress or force,stiffness "
                          "(tendon); t,X1,X2 (string); t,force (mtu)")
    cal.add_argument("--free", default=None,
                     help="comma-separated fields to fit (default tendon: r_a,r_f,E_hat; "
                          "string: E,eta; mtu: muscle.F_max,tendon.eta_t)")
    cal.add_argument("--preset", default=None,
                     help="parameters to start from: tendon " + ", ".join(PRESETS["tendon"])
                          + " (default cat_soleus); string " + ", ".join(PRESETS["string"])
                          + " (default: default); mtu " + ", ".join(PRESETS["mtu"]))
    cal.add_argument("--start", default=None,
                     help="start values in SI units, comma-separated FIELD=VALUE (dotted "
                          "for the mtu: muscle.F_max=30,tendon.eta_t=2), over the preset")
    cal.add_argument("--out", default=None, help="output directory (tendax-out/calibrate-*)")
    cal.add_argument("--steps", type=int, default=200, help="maximum L-BFGS iterations")
    cal.add_argument("--starts", type=int, default=1, help="multi-start: number of starts")
    cal.add_argument("--until", default="all", choices=("all", "fit_ok"),
                     help="multi-start: run every start to its end (all), or stop at the "
                          "first start whose fit is consistent with the noise (fit_ok; "
                          "starts run in order of their initial loss)")
    cal.add_argument("--workers", type=int, default=None,
                     help="multi-start: threads evaluating the starts (default: the "
                          "cores this process may use)")
    cal.add_argument("--noise", default=None,
                     help="noise sd of the data (SI), per channel: one value (all "
                          "channels), one per channel in record order (string: X1,X2, "
                          "e.g. 1e-5,7e-5) or by name (X1=1e-5,X2=7e-5); default "
                          "estimated (string: per channel, from the shooting stage's misfit)")
    cal.add_argument("--freq", type=float, default=None,
                     help="string: forcing frequency (Hz), default '# freq = ...' in the file")
    cal.add_argument("--method", default="auto",
                     choices=("auto", "single", "shooting", "continuation"),
                     help="string, mtu: single shooting, multiple shooting, continuation, "
                          "or auto (string: multiple shooting for a record of many "
                          "oscillation periods; mtu: single)")
    cal.add_argument("--segments", type=int, default=None,
                     help="multiple shooting: number of segments (default: string one per "
                          "two periods of the longitudinal mode, mtu 4)")
    cal.add_argument("--tendon-model", default="multiscale", choices=("multiscale", "linear"),
                     help="mtu: tendon law")
    cal.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    cal.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    cal.set_defaults(func=run_calibrate)


def _to_json(value):
    import equinox as eqx
    import numpy as np

    if isinstance(value, eqx.Module):
        out = {}
        for name in getattr(type(value), "__dataclass_fields__", {}):
            field = getattr(value, name)
            out[name] = _to_json(field)
        return {"type": type(value).__name__, **out}
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return str(value)
    return arr.tolist()


def _start(args):
    """The start parameters of `--preset` and `--start` (None: the fit's default)."""
    if args.preset is None and args.start is None:
        return None
    from .._internal._params import set_fields
    from ..mtu import MTUParams
    from ..string import StringParams
    from ..tendon import TendonParams

    cls = {"tendon": TendonParams, "string": StringParams, "mtu": MTUParams}[args.model]
    preset = args.preset or PRESETS[args.model][0]
    if preset not in PRESETS[args.model]:
        raise ValueError(f"--preset {preset!r} is not a {args.model} preset; choose from "
                         f"{', '.join(PRESETS[args.model])}.")
    params = cls() if preset == "default" else getattr(cls, preset)()
    values = {}
    for item in (args.start or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        try:
            values[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--start {item.strip()!r}: expected FIELD=VALUE with a number "
                             "in SI units, e.g. E_hat=1.5e9.") from None
        if not sep:
            raise ValueError(f"--start {item.strip()!r}: expected FIELD=VALUE.")
    try:
        params = set_fields(params, values)
    except ValueError as err:
        raise ValueError(f"--start: {err}") from None
    return params.check()


def run_calibrate(args: argparse.Namespace) -> int:
    """Load the curve, fit, write `params.json`, `fit.png`, `loss.png`; print a table."""
    # The models (and jax) load only here, after the arguments parsed.
    import numpy as np

    from .. import calibrate as models
    from ..calibrate import load_curve

    curve = load_curve(args.data)
    params0 = _start(args)
    noise = _noise(args.noise, _channels(args.model, curve))
    # True, not None (auto): a log file gets a bar line every 10 s too, so a long fit
    # is never silent; --no-progress hides it.
    kw = dict(steps=args.steps, n_starts=args.starts, progress=not args.no_progress)
    if args.starts > 1:
        kw.update(until=args.until, workers=args.workers)
    if args.free:
        kw["free"] = tuple(f.strip() for f in args.free.split(",") if f.strip())
    if not args.no_progress:
        print(f"tendax calibrate {args.model}: fitting {args.free or 'the default fields'} to "
              f"{args.data} (at most {args.steps} steps per start, {args.starts} start(s)); "
              "the first steps include compiling the model", file=sys.stderr, flush=True)
    if args.model == "tendon":
        res = models.fit_tendon(curve, params0, noise=noise, **kw)
        residuals = models.TendonResiduals(kind=models.tendon_data(curve)[0])
        data = models.tendon_data(curve, noise=noise)[1]
    elif args.model == "string":
        n = noise
        res = models.fit_string(curve, params0, freq=args.freq, noise=n, method=args.method,
                                n_segments=args.segments, **kw)
        residuals = models.StringResiduals()
        data = models.string_data(curve, freq=args.freq, noise=n)
    else:
        method = "single" if args.method == "auto" else args.method
        res = models.fit_mtu(curve, params0, tendon_model=args.tendon_model, noise=noise,
                             method=method, n_segments=args.segments, **kw)
        residuals = models.MTUResiduals(tendon_model=args.tendon_model)
        data = models.mtu_data(curve, noise=noise)
    out = args.out or os.path.join("tendax-out", f"calibrate-{args.model}")
    os.makedirs(out, exist_ok=True)
    report = {
        "model": args.model, "data": os.path.abspath(args.data), "free": list(res.free),
        "start": None if params0 is None else _to_json(params0),
        "values": res.values.tolist(), "converged": res.converged, "n_steps": res.n_steps,
        "stop_reason": res.stop_reason, "method": res.method, "fit_ok": res.fit_ok,
        "verdict": None if res.verdict is None else res.verdict.to_dict(),
        "wall_time": res.wall_time, "time_per_start": res.time_per_start,
        "start_losses": None if res.start_losses is None else [
            None if not np.isfinite(v) else float(v) for v in res.start_losses],
        "start_reasons": None if res.start_reasons is None else list(res.start_reasons),
        "noise_estimate": None if res.noise is None else np.ravel(res.noise).tolist(),
        "loss": res.loss, "loss_history": res.loss_history.tolist(),
        "uncertainty": None if res.uncertainty is None else res.uncertainty.to_dict(),
        "params": _to_json(res.params),
    }
    with open(os.path.join(out, "params.json"), "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2)
    if not args.no_figures:
        _figures(args.model, curve, residuals.predict(res.params, data), res, out)
    print(res.summary())
    print(f"wrote {out}")
    if not res.fit_ok:
        print(_bad_fit_message(args.model, res, _channels(args.model, curve)),
              file=sys.stderr)
        return 1
    return 0


def _channels(model, curve):
    """The channel columns of the record that `--noise` names."""
    if model == "string":
        return ("X1", "X2")
    if model == "mtu":
        return ("force",)
    return ("stress",) if "stress" in curve.names else ("stiffness",)


def _bad_fit_message(model, res, channels=()) -> str:
    """What a user can do about a fit whose residuals do not look like the noise
    (`channels`: the record's channel names, for the `--noise` hint)."""
    hints = []
    if model == "string" and res.method == "single shooting":
        hints.append("fit by multiple shooting (--method shooting), which removes the "
                     "phase ambiguity of a long oscillatory record")
    if res.start_losses is None:
        hints.append("try more starts (--starts 8)")
    if res.verdict is not None and not res.verdict.noise_known:
        named = ",".join(f"{n}=SD" for n in channels) if channels else "SD"
        hints.append(f"pass the noise level of the data for a chi^2 test (--noise {named}, "
                     "SI units)")
    if not res.converged:
        hints.append(f"allow more iterations (--steps; stopped: {res.stop_reason})")
    return ("error: the fit is bad: " + (res.verdict.reason if res.verdict else "no verdict")
            + ".\nThe values above are a local optimum, not an estimate. "
            + "; ".join(hints) + ".")


def _figures(model, curve, pred, res, out):
    """Write `fit.png` (data and fitted model) and `loss.png` (loss per iteration)."""
    from ._figures import use_file_backend

    use_file_backend()
    import matplotlib.pyplot as plt
    import numpy as np

    pred = np.asarray(pred)
    fig, axes = plt.subplots(1, 2 if model == "string" else 1, figsize=(9, 3.6),
                             squeeze=False)
    if model == "string":
        for i, name in enumerate(("X1", "X2")):
            ax = axes[0, i]
            ax.plot(curve["t"], curve[name] * 1e3, ".", label="data")
            ax.plot(curve["t"], pred[:, i] * 1e3, "-", label="fit")
            ax.set(xlabel="t (s)", ylabel=f"{name} (mm)")
    else:
        ax = axes[0, 0]
        if model == "mtu":
            x, y, labels = curve["t"], curve["force"], ("t (s)", "force (N)")
        elif "strain" in curve:
            x, y, labels = curve["strain"], curve["stress"] / 1e6, ("strain (-)", "stress (MPa)")
            pred = pred / 1e6
        else:
            x, y = curve["force"], curve["stiffness"] / 1e3
            labels = ("force (N)", "stiffness (N/mm)")
            pred = pred / 1e3
        ax.plot(x, y, ".", label="data")
        ax.plot(x, pred, "-", label="fit")
        ax.set(xlabel=labels[0], ylabel=labels[1])
    axes[0, 0].legend()
    from ..plot._posterior import value_text

    unc = getattr(res, "uncertainty", None)
    errs = (list(np.asarray(unc.stderr)) if unc is not None and unc.stderr is not None
            else [None] * len(res.free))
    fig.suptitle(f"fitted {model} model: " + ", ".join(
        value_text(res.params, n, float(v), None if e is None else float(e))
        for n, v, e in zip(res.free, res.values, errs, strict=True)), fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fit.png"), dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ax.semilogy(res.loss_history, "o-", ms=3)
    ax.set(xlabel="iteration", ylabel="loss 0.5 sum r^2", title="L-BFGS loss")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "loss.png"), dpi=120)
    plt.close(fig)


def _noise(text, names):
    """`--noise`: None, one float (a one-channel fit), or a tuple with one float per
    channel of `names` (the record's channel columns, e.g. `("X1", "X2")`).

    Accepts one value (every channel), one value per channel in the order of `names`
    (`1e-5,7e-5`), or every channel by name (`X1=1e-5,X2=7e-5`).

    **Raises:** `ValueError` for a wrong count, an unknown, repeated or missing name,
    a mix of named and plain values, or a value that is not a number > 0.
    """
    if text is None:
        return None
    names = tuple(names)
    items = [v.strip() for v in str(text).split(",") if v.strip()]
    order = ",".join(names)
    example = ",".join(f"{n}={v}" for n, v in zip(names, ("1e-5", "7e-5", "2e-5"),
                                                    strict=False))
    form = (f"one value (all channels), {len(names)} values in the order {order}, or "
            f"{example}" if len(names) > 1 else f"one value for {names[0]}")
    named = [i for i in items if "=" in i]
    if named and len(named) != len(items):
        raise ValueError(f"--noise {text!r}: name every channel or none; takes {form}.")
    values = {}
    for item in items:
        name, _, value = item.rpartition("=") if named else ("", "", item)
        name = name.strip()
        if named and name not in names:
            raise ValueError(f"--noise {text!r}: {name!r} is not a channel of this record "
                             f"({order}); takes {form}.")
        if named and name in values:
            raise ValueError(f"--noise {text!r}: {name!r} given twice; takes {form}.")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not number > 0 or number == float("inf"):
            raise ValueError(f"--noise {text!r}: {value.strip()!r} is not a noise sd > 0 "
                             f"in SI units; takes {form}.")
        values[name if named else len(values)] = number
    if named:
        missing = [n for n in names if n not in values]
        if missing:
            raise ValueError(f"--noise {text!r}: no value for {', '.join(missing)}; takes "
                             f"{form}.")
        out = [values[n] for n in names]
    elif len(values) in (1, len(names)):
        out = [values[k] for k in range(len(values))] * (len(names) // len(values))
    else:
        raise ValueError(f"--noise {text!r}: {len(values)} values for {len(names)} "
                         f"channel(s) ({order}); takes {form}.")
    return out[0] if len(names) == 1 else tuple(out)
