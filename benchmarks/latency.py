"""Benchmark: cold-start latency (time to the first answer) of tendax and its compiled peers.

Every case runs in a fresh Python process (`subprocess.run([sys.executable, "-c", code])`),
which prints one JSON line. In the child:

- `import`: `import jax, tendax` and the tendax submodule the case uses;
- the first call (building the inputs included) split by `jax.monitoring` duration
  events: `trace` (`/jax/core/compile/jaxpr_trace_duration`), `lower`
  (`.../jaxpr_to_mlir_module_duration`) and `compile` (`.../backend_compile_duration`,
  which with a warm persistent cache is the cache read); `run` = first call minus the
  union of those events' time spans;
- `warm`: best of `--reps` further calls with other parameter values of the same shapes;
  `retraced` says whether any trace/lower/compile event fired during them.

`total` is the parent's clock from launching the interpreter to the child's first
answer. Each tendax case runs twice: with an empty persistent compilation cache
(`TENDAX_CACHE_DIR` = a fresh folder: `cold`) and again with that same, now filled,
cache (`warm`); `--no-cache` runs it once with `TENDAX_NO_COMPILE_CACHE=1` (`off`).
`cli_sweep` times the whole `tendax string sweep --out <tmp>` command (defaults; also
with `--no-figures`). The peers solve W1 in fresh processes too: numbalsoda LSODA
(`compile` = numba's cfunc compile in `_peer_models.numba_cfuncs()`) and casadi CVODES
(`compile` = building the integrator), at the rtols that reach error <= 1e-6 in
`docs/performance.md` (3e-11 and 1e-11; atol = 1e-2 x rtol as in `peers.py`).

Cases: `w1` (`jax.jit(jax.vmap(simulate))` over the 12 W1 frequencies, 60 s, rtol 1e-8,
atol 1e-10), `simulate` (1.75 Hz, 10 s), `fixed_end_contraction` (cat soleus, multiscale
tendon), `simulate_contraction` (DeGroote unit, default path), `stress_strain` (cat
soleus, 200 strains), `fit_string` (E alone, on a 1 s record made by `simulate`),
`cli_sweep`.

Usage::

    python benchmarks/latency.py [--quick] [--cases w1,simulate,...] [--reps N]
        [--no-cache] [--peers numbalsoda,cvodes|none]

`--quick`: W1 over 3 s, a short CLI sweep (3 periods after 1), and by default only w1,
simulate and stress_strain. Writes `benchmarks/results/latency.{json,md}`
(`--quick`: `latency_quick.*`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS_DIR, load_average, markdown_table, write_results  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ALL_CASES = ("w1", "simulate", "fixed_end_contraction", "simulate_contraction",
             "stress_strain", "fit_string", "cli_sweep")
QUICK_CASES = ("w1", "simulate", "stress_strain")
PEER_RTOL = {"numbalsoda": 3e-11, "cvodes": 1e-11}  # docs/performance.md, error <= 1e-6
ATOL_SCALE = 1e-2  # peers.py's default: atol = 1e-2 x rtol (tendax W1: 1e-8, 1e-10)

# The child's frame: $IMPORTS, $PREPARE (inputs not part of the answer, e.g. the fit's
# record: timed apart) and $SETUP (defines `answer(k)`, k = 0 the first call) are filled
# in per case. The epoch clock `time.time()` is comparable with the parent's.
HARNESS = """
import time
T_UP = time.time()
t0 = time.perf_counter()
$IMPORTS
import_s = time.perf_counter() - t0
import json, sys
KINDS = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower",
         "backend_compile_duration": "compile"}
acc = dict.fromkeys(KINDS.values(), 0.0)
n = dict.fromkeys(acc, 0) | {"cache_hits": 0, "cache_misses": 0}
spans = []
def on_duration(event, secs, **kw):
    for key, kind in KINDS.items():
        if key in event:
            acc[kind] += secs
            n[kind] += 1
def on_span(event, start, end, **kw):
    if any(key in event for key in KINDS):
        spans.append((start, end))
def on_event(event, **kw):
    for key in ("cache_hits", "cache_misses"):
        n[key] += event.endswith("/" + key)
if "jax" in sys.modules:  # the peers' children do not import jax
    from jax import monitoring
    monitoring.register_event_duration_secs_listener(on_duration)
    monitoring.register_event_time_span_listener(on_span)
    monitoring.register_event_listener(on_event)
t0 = time.perf_counter()
$PREPARE
prepare_s = time.perf_counter() - t0
acc.update(dict.fromkeys(acc, 0.0)); spans.clear(); w0 = time.time()
t0 = time.perf_counter()
$SETUP
answer(0)
first_call_s = time.perf_counter() - t0
T_ANSWER = time.time()
covered, end = 0.0, w0  # union of the event spans: nested ones counted once
for a, b in sorted(spans):
    covered += max(0.0, b - max(a, end))
    end = max(end, b)
phases, counts = dict(acc), dict(n)
warm = []
for k in range(1, $REPS + 1):
    t0 = time.perf_counter()
    answer(k)
    warm.append(time.perf_counter() - t0)
retraced = any(n[kind] > counts[kind] for kind in acc)
print("LATENCY_JSON " + json.dumps(dict(
    t_up=T_UP, t_answer=T_ANSWER, import_s=import_s, prepare_s=prepare_s,
    first_call_s=first_call_s, run_s=first_call_s - covered, warm_s=min(warm),
    warm_times_s=warm, retraced=retraced, events=counts, **phases)), flush=True)
"""

PEER_PATH = f"import sys\nsys.path.insert(0, {HERE!r})  # _peer_models\n"
CASES = {
    "w1": dict(
        imports="import jax, tendax\nimport numpy as np\nimport tendax.string\n"
        "from tendax.string import StringParams, simulate",
        setup="""
T1 = $T_W1
ts = np.linspace(0.0, T1, int(round(T1 / 0.02)) + 1)
FREQS = np.arange(1, 13) * 0.25
def one(f, E):  # peers.tendax_traj_fn, default solver and adjoint
    sol = simulate(StringParams.human_tendon(E=E), f, T1, ts=ts, rtol=1e-8, atol=1e-10,
                   throw=False)
    return sol.ys, sol.num_steps, sol.result
fn = jax.jit(jax.vmap(one))
def answer(k):
    return jax.block_until_ready(fn(FREQS, np.full(12, 20e6 * (1 + 0.01 * k))))
"""),
    "simulate": dict(
        imports="import jax, tendax\nimport numpy as np\nimport tendax.string\n"
        "from tendax.string import StringParams, simulate",
        setup="""
ts = np.linspace(0.0, 10.0, 501)
def answer(k):
    p = StringParams.human_tendon(E=20e6 * (1 + 0.01 * k))
    return jax.block_until_ready(simulate(p, 1.75, 10.0, ts=ts).ys)
"""),
    "fixed_end_contraction": dict(
        imports="import jax, tendax\nimport tendax.mtu\n"
        "from tendax import MuscleParams, TendonParams\n"
        "from tendax.mtu import fixed_end_contraction",
        setup="""
F0 = MuscleParams.cat_soleus().F_max
def answer(k):
    m = MuscleParams.cat_soleus(F_max=F0 * (1 + 0.01 * k))
    res = fixed_end_contraction(m, TendonParams.cat_soleus(), tendon_model="multiscale")
    return jax.block_until_ready(res)
"""),
    "simulate_contraction": dict(
        imports="import jax, tendax\nimport tendax.mtu\n"
        "from tendax.mtu import DeGrooteTendon, MuscleTendonUnit, simulate_contraction\n"
        "from tendax.muscle import DeGrooteParams",
        setup="""
F0 = DeGrooteParams().F_max
def answer(k):
    unit = MuscleTendonUnit(DeGrooteParams(F_max=F0 * (1 + 0.01 * k)), DeGrooteTendon())
    return jax.block_until_ready(simulate_contraction(unit))
"""),
    "stress_strain": dict(
        imports="import jax, tendax\nimport numpy as np\nimport tendax.tendon\n"
        "from tendax import TendonParams\nfrom tendax.tendon import stress_strain",
        setup="""
E0, eps = TendonParams.cat_soleus().E_hat, np.linspace(0.002, 0.06, 200)
def answer(k):
    p = TendonParams.cat_soleus(E_hat=E0 * (1 + 0.01 * k))
    return jax.block_until_ready(stress_strain(p, eps).sigma_t)
"""),
    "fit_string": dict(
        imports="import jax, tendax\nimport numpy as np\nimport tendax.calibrate\n"
        "from tendax import StringParams\nfrom tendax.calibrate import fit_string\n"
        "from tendax.string import simulate",
        prepare="""
ts = np.linspace(0.0, 1.0, 41)  # the record: 1 s at 1.5 Hz, Table-1 truth (E 20 MPa)
ys = np.asarray(simulate(StringParams(), 1.5, 1.0, ts=ts).ys)
data = {"t": ts, "X1": ys[:, 0], "X2": ys[:, 1]}
""",
        setup="""
def answer(k):  # starts 26, 25, 24, ... MPa
    res = fit_string(data, StringParams(E=26e6 - 1e6 * k), free=("E",), freq=1.5,
                     progress=False)
    return float(res.values[0])
"""),
    "numbalsoda": dict(
        imports=PEER_PATH + "import numpy as np\nimport numba, numbalsoda\n"
        "from numbalsoda import lsoda\nimport _peer_models as pm",
        setup="""
f, _ = pm.numba_cfuncs()  # numba compiles both cfuncs here
def answer(k):
    for fr in FREQS:
        c = pm.coefficients(fr, E=20e6 * (1 + 0.01 * k))
        lsoda(f.address, np.zeros(4), ts, data=c, rtol=RTOL, atol=ATOL, mxstep=100_000_000)
"""),
    "cvodes": dict(
        imports=PEER_PATH + "import numpy as np\nimport casadi as ca\nimport _peer_models as pm",
        setup="""
opts = dict(reltol=RTOL, abstol=ATOL, max_num_steps=100_000_000)
F = ca.integrator("F", "cvodes", pm.casadi_dae(), 0.0, ts[1:], opts)
def answer(k):
    for fr in FREQS:
        F(x0=np.zeros(4), p=[20e6 * (1 + 0.01 * k), pm.TABLE1["eta"], fr])
"""),
}
PEER_PRELUDE = """
t_build = time.perf_counter()
T1, RTOL, ATOL = $T_W1, $RTOL, $ATOL
ts = np.linspace(0.0, T1, int(round(T1 / 0.02)) + 1)
FREQS = np.arange(1, 13) * 0.25
"""


def child_code(case, t_w1, reps):
    spec = CASES[case]
    setup = spec["setup"]
    if case in PEER_RTOL:  # no jax: the phases are the peer's own (build = "compile")
        rtol = PEER_RTOL[case]
        setup = PEER_PRELUDE + setup + "\nbuild_s = time.perf_counter() - t_build\n"
        setup = setup.replace("$RTOL", repr(rtol)).replace("$ATOL", repr(rtol * ATOL_SCALE))
    code = (HARNESS.replace("$IMPORTS", spec["imports"]).replace("$PREPARE", spec.get(
        "prepare", "pass")).replace("$SETUP", setup).replace("$REPS", str(reps)))
    if case in PEER_RTOL:  # the peers' build time is the "compile" phase
        code = code.replace("**phases)", "**phases, peer_build_s=build_s)")
    return code.replace("$T_W1", repr(float(t_w1)))


def child_env(cache_dir):
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # tendax leaves a user's cache alone
    if cache_dir is None:
        env["TENDAX_NO_COMPILE_CACHE"] = "1"
    else:
        env.pop("TENDAX_NO_COMPILE_CACHE", None)
        env["TENDAX_CACHE_DIR"] = cache_dir
    return env


def run_child(case, cache, env, t_w1, reps):
    """One fresh interpreter; the row from its JSON line (or an `error`)."""
    t_launch = time.time()
    proc = subprocess.run([sys.executable, "-c", child_code(case, t_w1, reps)], env=env,
                          capture_output=True, text=True, cwd=os.path.dirname(HERE))
    row = dict(case=case, cache=cache, process_s=time.time() - t_launch)
    line = [x for x in proc.stdout.splitlines() if x.startswith("LATENCY_JSON ")]
    if proc.returncode or not line:
        return row | dict(error=(proc.stderr or proc.stdout)[-2000:])
    out = json.loads(line[-1].split(" ", 1)[1])
    if "peer_build_s" in out:
        out.update(trace=None, lower=None, compile=out["peer_build_s"],
                   run_s=out["first_call_s"] - out["peer_build_s"])
    return row | out | dict(total_s=out["t_answer"] - t_launch,
                            python_start_s=out["t_up"] - t_launch)


def run_cli(label, extra, env, quick):
    """`tendax string sweep --out <tmp>`, the whole command timed from the parent."""
    exe = shutil.which("tendax")
    cmd = [exe] if exe else [sys.executable, "-m", "tendax"]
    with tempfile.TemporaryDirectory(prefix="tendax-latency-out-") as out:
        cmd += ["string", "sweep", "--out", out] + extra
        cmd += ["--periods", "3", "--transient", "1"] if quick else []
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        total = time.perf_counter() - t0
    row = dict(case=label, cache=None, command=" ".join(cmd[1:]), total_s=total)
    return row | (dict(error=proc.stderr[-2000:]) if proc.returncode else {})


def peer_available(name):
    mods = {"numbalsoda": "import numba, numbalsoda", "cvodes": "import casadi"}[name]
    return subprocess.run([sys.executable, "-c", mods], capture_output=True).returncode == 0


def main(argv=None):
    ap = argparse.ArgumentParser(description="Cold-start latency (first answer) of tendax "
                                 "cases and of numbalsoda / casadi CVODES on W1.")
    ap.add_argument("--quick", action="store_true", help="W1 over 3 s, fewer cases")
    ap.add_argument("--cases", default=None, help=f"comma-separated subset of {ALL_CASES}")
    ap.add_argument("--reps", type=int, default=3, help="warm calls (best of N)")
    ap.add_argument("--no-cache", action="store_true",
                    help="one run per case with TENDAX_NO_COMPILE_CACHE=1")
    ap.add_argument("--peers", default="numbalsoda,cvodes",
                    help="peers run on W1 along with the w1 case ('none': no peers)")
    ap.add_argument("--out", default=None, help="results name (default latency[_quick])")
    args = ap.parse_args(argv)
    cases = args.cases.split(",") if args.cases else list(QUICK_CASES if args.quick
                                                          else ALL_CASES)
    if set(cases) - set(ALL_CASES):
        ap.error(f"unknown case(s): {sorted(set(cases) - set(ALL_CASES))}")
    peers = [] if args.peers == "none" or "w1" not in cases else args.peers.split(",")
    t_w1 = 3.0 if args.quick else 60.0
    results = dict(quick=args.quick, t_w1=t_w1, reps=args.reps, cases=cases, peers=peers,
                   peer_rtol=PEER_RTOL, atol_scale=ATOL_SCALE, notes=[],
                   load_average_start=load_average())
    print(f"latency: cases {cases}, peers {peers}, load {load_average()}", flush=True)

    rows = []
    for case in cases:
        with tempfile.TemporaryDirectory(prefix="tendax-latency-cache-") as tmp:
            modes = [("off", None)] if args.no_cache else [("cold", tmp), ("warm", tmp)]
            for cache, folder in modes:  # "warm" reuses the folder "cold" filled
                env = child_env(folder)
                if case == "cli_sweep":
                    new = [run_cli(f"cli_sweep{x}", [x] if x else [], env, args.quick)
                           | dict(cache=cache) for x in ("", "--no-figures")]
                else:
                    new = [run_child(case, cache, env, t_w1, args.reps)]
                for r in new:
                    rows.append(r)
                    print(f"  {r['case']:22s} {cache:5s} "
                          + (f"ERROR {r['error'][-300:]}" if "error" in r
                             else f"total {r['total_s']:.2f} s"), flush=True)
    for peer in peers:
        if not peer_available(peer):
            note = f"{peer}: not importable here; row skipped"
            results["notes"].append(note)
            print("  " + note, flush=True)
            continue
        rows.append(run_child(peer, None, dict(os.environ), t_w1, args.reps))
        print(f"  {peer:22s} total {rows[-1].get('total_s', float('nan')):.2f} s", flush=True)

    results["rows"] = rows
    results["ratios"] = ratios(rows)
    results["load_average_end"] = load_average()
    name = args.out or ("latency_quick" if args.quick else "latency")
    table = make_table(results)
    write_results(name, results, table)
    print(table)
    print(f"wrote {RESULTS_DIR / name}.json")


def ratios(rows):
    """W1 first answer over each peer's; each case's warm-cache first answer / warm call."""
    ok = {(r["case"], r["cache"]): r for r in rows if "error" not in r}
    out = {}
    for cache in ("cold", "warm", "off"):
        for peer in PEER_RTOL:
            if ("w1", cache) in ok and (peer, None) in ok:
                out[f"w1 {cache} / {peer} first answer"] = (
                    ok["w1", cache]["total_s"] / ok[peer, None]["total_s"])
    for (case, cache), r in ok.items():
        if cache in ("warm", None) and r.get("warm_s"):
            label = f"{case} ({cache})" if cache else case
            out[f"{label} first answer / warm call"] = r["total_s"] / r["warm_s"]
    return out


def make_table(results):
    def cell(r, key):
        v = r.get(key)
        return "-" if v is None else v

    rows = [[r["case"], r["cache"] or "-", cell(r, "total_s")]
            + (["error"] + ["-"] * 6 if "error" in r else
               [cell(r, k) for k in ("import_s", "trace", "lower", "compile", "run_s",
                                     "warm_s", "retraced")])
            for r in results["rows"]]
    out = [f"### Cold-start latency{' (quick)' if results['quick'] else ''}\n\n",
           f"Load average {results['load_average_start']} at the start, "
           f"{results['load_average_end']} at the end, on {os.cpu_count()} shared cores. "
           f"W1: 12 frequencies x {results['t_w1']:g} s. Times in s; warm: best of "
           f"{results['reps']} later calls in the same process.\n\n",
           markdown_table(["case", "cache", "total (s)", "import", "trace", "lower",
                           "compile", "run", "warm (s)", "retraced"], rows), "\n"]
    out += [f"- {k}: {v:.3g}\n" for k, v in results["ratios"].items()]
    out += [f"- note: {n}\n" for n in results["notes"]]
    return "".join(out)


if __name__ == "__main__":
    main()
