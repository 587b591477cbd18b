"""The `tendax` command line without solves: every option described with its default,
option errors that name the option, the sweep's added frequencies in its help, the
Lyapunov legend and cost, and progress bars that stay small in a log file."""

import argparse
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT

from tendax.cli import build_parser, main


def _commands(parser, path=()):
    """`(command path, parser)` of every subcommand, recursively."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name), sub
                yield from _commands(sub, (*path, name))


COMMANDS = dict(_commands(build_parser()))
DESCRIBED = sorted(COMMANDS)


@pytest.mark.parametrize("path", DESCRIBED, ids=" ".join)
def test_every_option_is_described_with_its_default(path):
    sub = COMMANDS[path]
    text = sub.format_help()
    for action in sub._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert action.help and len(action.help) > 8, (path, action.dest)
        if action.default not in (None, False) and action.option_strings:
            # ArgumentDefaultsHelpFormatter (textwrap may break inside the value).
            assert "(default:" in sub._get_formatter()._get_help_string(action), action.dest
    assert "(default:" in text or not any(a.option_strings for a in sub._actions[1:])


@pytest.mark.parametrize("command", [("string", "sweep"), ("string", "lyapunov")])
@pytest.mark.parametrize("bad, why", [("abc", "'abc' is not a number"),
                                      ("2:1:0.5", "stop >= start"),
                                      ("0,1", "> 0 Hz")])
def test_bad_freqs_names_the_option(command, bad, why, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*command, "--freqs", bad])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "argument --freqs:" in err and why in err, err


def test_freqs_parse_to_arrays():
    args = build_parser().parse_args(["string", "sweep", "--freqs", "1:2:0.5"])
    np.testing.assert_allclose(args.freqs, [1.0, 1.5, 2.0])
    args = build_parser().parse_args(["string", "lyapunov", "--freqs", "1:2:0.5,1.25"])
    np.testing.assert_allclose(args.freqs, [1.0, 1.25, 1.5, 2.0])
    # The defaults go through the same conversion.
    np.testing.assert_allclose(build_parser().parse_args(["string", "sweep"]).freqs,
                               0.25 * np.arange(1, 13), rtol=1e-14)


def test_sweep_help_states_the_added_runs():
    text = COMMANDS[("string", "sweep")].format_help()
    for value in ("1.625", "1.875", "0.125 Hz"):
        assert value in text


def test_help_is_jax_free_from_a_subprocess():
    out = subprocess.run([sys.executable, "-m", "tendax.cli", "string", "lyapunov", "--help"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    for words in ("--batch", "(default: 400.0)", "progress", "cost"):
        assert words in out.stdout, words


def test_lyapunov_legend_explains_every_column():
    from tendax.cli._lyapunov import LEGEND, table

    rows = dict(freqs=np.array([1.0]), exponents=np.array([[0.01, -0.1, -0.2, -3.0]]),
                spread=np.full((1, 4), 0.002), window=np.array([400.0]),
                section_rate=np.array([-0.1]), rho=np.array([0.25]),
                locked_period=np.array([4]), free_ratio=np.array([1.25]),
                dominant_ratio=np.array([1.0]))
    head, rule, row = table(rows, beta=3.0)
    legend = " ".join(LEGEND)
    for column in [c.strip() for c in head.strip("|").split("|")][1:]:
        name = column.split(" (")[0].split(" = ")[0]
        assert name in legend, name
    assert "4 (1/4)" in row and "non-chaotic" in row
    # The same exponent over a 20 s window: its band (3 spread + 2/T = 0.106 1/s) is
    # wider than 5 % of f, so the sign is not judged.
    short = {**rows, "window": np.array([20.0])}
    assert "undecided" in table(short, beta=3.0)[2]


@pytest.mark.parametrize("lam1, spread, window, freq, verdict", [
    (0.5, 0.01, 400.0, 1.0, "chaotic"),        # far above its band
    (0.08, 0.01, 20.0, 1.5, "undecided"),      # the short window: band 0.13 1/s
    (0.004, 0.001, 2000.0, 1.0, "non-chaotic"),  # inside a band narrower than 0.05 f
    (0.08, 0.01, 20.0, None, "non-chaotic"),   # no frequency: the two-way verdict
])
def test_lyapunov_verdict(lam1, spread, window, freq, verdict):
    from tendax.string import lyapunov_verdict

    assert lyapunov_verdict(lam1, spread, window, freq) == verdict


def test_lyapunov_cost_estimate():
    from tendax.cli._lyapunov import window_cost

    cost = window_cost(np.array([1.0, 2.0]), window=400.0, transient=40.0, intervals=400,
                       saves=64)
    # Periods are divisors of the 25600 samples nearest f * window: 400 and 800.
    assert cost["periods"] == [400, 800]
    assert cost["model_time"] == pytest.approx(2 * 440.0)
    assert cost["forcing_periods"] == pytest.approx(400 + 40 + 800 + 80)


def test_redirected_progress_is_small(tmp_path, monkeypatch):
    """Redirected solves with a bar: diffrax's own (redrawn every 20 steps) against
    tendax's (redrawn at most every 30 s off a terminal), each into its own file."""
    import diffrax
    import jax.numpy as jnp

    from tendax._internal._progress import progress_meter

    sizes = {}
    for name, meter in (("diffrax", diffrax.TqdmProgressMeter()),
                        ("tendax", progress_meter(True))):
        with open(tmp_path / f"{name}.log", "w") as log:
            monkeypatch.setattr(sys, "stderr", log)  # where tqdm writes by default
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(lambda t, y, a: -y), diffrax.Euler(), 0.0, 1.0, 5e-4,
                jnp.ones(1), max_steps=10_000, progress_meter=meter)
            monkeypatch.undo()
        assert int(sol.stats["num_steps"]) == 2000
        sizes[name] = (tmp_path / f"{name}.log").stat().st_size
    # 2000 steps: diffrax redraws 100 times; tendax's bar is drawn when it starts and
    # ends (and at most every 30 s between).
    assert sizes["diffrax"] > 3_000 and sizes["tendax"] < 400, sizes


def test_lyapunov_batches_are_padded_and_joined(monkeypatch, capsys):
    """5 frequencies in batches of 2: three solves of 2 (one compilation), rows in order."""
    import tendax.string
    from tendax.cli._lyapunov import _solve_in_batches

    sizes = []

    def fake_sweep(params, freqs, **kw):
        sizes.append(len(freqs))
        k = int(10 * freqs[0])  # sections of different lengths per call
        return dict(freqs=np.asarray(freqs), periods=np.round(40 * freqs),
                    sections=np.ones((len(freqs), k, 2)))

    monkeypatch.setattr(tendax.string, "lyapunov_sweep", fake_sweep)
    args = argparse.Namespace(batch=2, no_progress=True, window=40.0, transient=0.0,
                              intervals=1, saves=1, forcing="additive", solver=None,
                              rtol=1e-8, atol=1e-10, max_steps=10)
    freqs = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    rows = _solve_in_batches(None, freqs, args, np.round(40 * freqs))
    assert sizes == [2, 2, 2]
    np.testing.assert_array_equal(rows["freqs"], freqs)
    assert rows["sections"].shape == (5, 30, 2)
    assert np.isnan(rows["sections"][0, 10:]).all() and not np.isnan(rows["sections"][4]).any()
    # With the bar on: one remaining-time estimate (tqdm's own is left out).
    sizes.clear()
    args.no_progress = False
    _solve_in_batches(None, freqs, args, np.round(40 * freqs))
    err = capsys.readouterr().err
    assert "s left" in err and "should take" not in err and "<" not in err.split("]")[0]


def _error_of(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("argv, says", [
    (["string", "sweep", "--freq", "1"], "--freq -> --freqs"),  # no silent abbreviation
    (["string", "sweep", "--rtoll", "1e-9"], "--rtoll -> --rtol"),
    (["string", "swep"], "did you mean 'sweep'"),
    (["mtu", "contract", "--contraction", "stretsh"], "did you mean 'stretch'"),
])
def test_a_mistyped_option_or_choice_is_refused_with_a_suggestion(argv, says, capsys):
    assert says in _error_of(argv, capsys)


@pytest.mark.parametrize("argv, option", [
    (["calibrate", "tendon", "--data", "missing.csv"], "--data"),
    (["mtu", "contract", "--osim", "missing.osim", "--name", "soleus"], "--osim"),
    (["mtu", "contract", "--contraction", "file", "--length-csv", "missing.csv"],
     "--length-csv"),
    (["mtu", "contract", "--excitation-csv", "missing.csv"], "--excitation-csv"),
])
def test_a_missing_input_file_is_reported_before_jax_is_imported(argv, option, tmp_path):
    # A fresh interpreter: the error comes from parsing, with jax never imported.
    code = ("import sys\nfrom tendax.cli import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit as e:\n    print('jax' in sys.modules, e.code)\n")
    proc = subprocess.run([sys.executable, "-c", code, *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["False", "2"], proc.stdout + proc.stderr
    assert f"argument {option}: no such file: 'missing" in proc.stderr


@pytest.mark.parametrize("path", [p for p in DESCRIBED if any(
    "--out" in a.option_strings for a in COMMANDS[p]._actions)], ids=" ".join)
def test_every_command_writes_under_one_output_folder(path):
    # One convention: tendax-out/<family>[-<action>] unless --out says otherwise
    # (calibrate's default, None, becomes tendax-out/calibrate-<model>).
    out = next(a for a in COMMANDS[path]._actions if "--out" in a.option_strings)
    assert out.default is None or str(out.default).startswith("tendax-out/"), out.default
