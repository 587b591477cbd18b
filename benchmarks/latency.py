"""Benchmark: cold-start latency (the first answer) of tendax and of its compiled peers.

Every case runs in a fresh interpreter (`python -c`) that prints one JSON line: `import`
(`import jax, tendax` and the submodule used), the first call (inputs built inside it)
split by the `jax.monitoring` events `/jax/core/compile/jaxpr_trace_duration` (trace),
`jaxpr_to_mlir_module_duration` (lower) and `backend_compile_duration` (compile; with a
warm persistent cache, the cache read), `run` = first call less the union of those spans,
and `warm`: the best of `--reps` later calls with other parameter values of the same
shapes (`retraced`: whether any of those events fired during them). `total` is the
parent's clock from launching the interpreter to the first answer. The JSON also has the
persistent-cache requests, hits and writes, and why JAX refused to store a program
(`not_cached`, e.g. host callbacks). Each tendax case runs with an empty cache
(`TENDAX_CACHE_DIR` = a fresh folder: `cold`), then with the same, now filled, one
(`warm`); `--no-cache`: once, with `TENDAX_NO_COMPILE_CACHE=1` (`off`).

Cases: `w1` (`jax.jit(jax.vmap(tendax.string.simulate))` over the 12 W1 frequencies,
60 s saved every 0.02 s, rtol 1e-8, atol 1e-10, as `peers.tendax_traj_fn`), `simulate`
(1.75 Hz, 10 s), `fixed_end_contraction` (cat soleus, multiscale tendon),
`simulate_contraction` (DeGroote unit, default path), `stress_strain` (cat soleus, 200
strains), `fit_string` (E alone, on a 1 s record made by `simulate`: `prepare_s`, outside
the split), `cli_sweep` (the whole `tendax string sweep --out <tmp>` command: as shipped,
`--no-figures`, `--no-figures --no-progress`). Peers, on W1 in fresh processes at the rtol
reaching error <= 1e-6 in `docs/performance.md` (atol = 1e-2 x rtol, as `peers.py`):
numbalsoda LSODA, 3e-11 (`compile`: numba in `_peer_models.numba_cfuncs()`), and casadi
CVODES, 1e-11 (`compile`: building the integrator); one that does not import is skipped.

Usage::

    python benchmarks/latency.py [--quick] [--cases w1,simulate,...] [--reps N]
        [--no-cache] [--peers numbalsoda,cvodes|none]

`--quick`: W1 over 3 s, a short CLI sweep (3 periods after 1) and, without `--cases`, only
w1, simulate and stress_strain. Writes `benchmarks/results/latency.{json,md}` (`--quick`:
`latency_quick.*`).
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

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _common import RESULTS_DIR, load_average, markdown_table, write_results  # noqa: E402

ALL_CASES = ("w1", "simulate", "fixed_end_contraction", "simulate_contraction",
             "stress_strain", "fit_string", "cli_sweep")
QUICK_CASES = ("w1", "simulate", "stress_strain")
# The sweep's bar advances on the host between chunks (no host callback in the program), so
# the three variants show what the figures and the bar cost, cold and from the cache.
CLI_VARIANTS = {"cli_sweep": [], "cli_sweep --no-figures": ["--no-figures"],
                "cli_sweep --no-figures --no-progress": ["--no-figures", "--no-progress"]}
PEER_RTOL = {"numbalsoda": 3e-11, "cvodes": 1e-11}  # docs/performance.md, error <= 1e-6
ATOL_SCALE = 1e-2  # peers.py: atol = 1e-2 x rtol for every method (tendax W1: 1e-8, 1e-10)

# The child: $IMPORTS (timed), $PREPARE (inputs that are not the answer), $SETUP (defines
# `answer(k)`; k = 0 is the first call). `time.time()` is comparable with the parent's.
HARNESS = """
import time
T_UP = time.time()
t0 = time.perf_counter()
$IMPORTS
import_s = time.perf_counter() - t0
import json, logging, sys
KINDS = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower",
         "backend_compile_duration": "compile"}
CACHE = {"compile_requests_use_cache": "cache_requests", "cache_hits": "cache_hits",
         "cache_misses": "cache_writes"}  # jax records "cache_misses" as it writes
acc = dict.fromkeys(KINDS.values(), 0.0)
n = dict.fromkeys(acc, 0) | dict.fromkeys(CACHE.values(), 0)
spans, not_cached = [], {}
def on_duration(event, secs, **kw):
    for key, kind in KINDS.items():
        if key in event:
            acc[kind] += secs
            n[kind] += 1
def on_span(event, start, end, **kw):
    if any(key in event for key in KINDS):
        spans.append((start, end))
def on_event(event, **kw):
    if "/compilation_cache/" in event and event.rsplit("/", 1)[-1] in CACHE:
        n[CACHE[event.rsplit("/", 1)[-1]]] += 1
class WhyNot(logging.Handler):  # jax logs (DEBUG) why it does not store a program
    def emit(self, rec):
        head, _, rest = rec.getMessage().partition("Not writing persistent cache entry for '")
        if rest and "seconds to compile" not in rest:  # small programs are not stored
            name, _, why = rest.partition("' because ")
            not_cached[name] = why.split(" (")[0]
if "jax" in sys.modules:  # the peers' children do not import jax
    from jax import monitoring
    monitoring.register_event_duration_secs_listener(on_duration)
    monitoring.register_event_time_span_listener(on_span)
    monitoring.register_event_listener(on_event)
    log = logging.getLogger("jax._src.compiler")
    log.setLevel(logging.DEBUG)
    log.addHandler(WhyNot())
    log.propagate = False
t0 = time.perf_counter()
$PREPARE
prepare_s = time.perf_counter() - t0
acc.update(dict.fromkeys(acc, 0.0)); spans.clear(); w0 = time.time()
t0 = time.perf_counter()
$SETUP
answer(0)
first_call_s = time.perf_counter() - t0
T_ANSWER = time.time()
covered, end = 0.0, w0  # the union of the event spans: a nested one counts once
for a, b in sorted(spans):
    covered += max(0.0, b - max(a, end))
    end = max(end, b)
phases, counts, warm = dict(acc), dict(n), []
for k in range(1, $REPS + 1):
    t0 = time.perf_counter()
    answer(k)
    warm.append(time.perf_counter() - t0)
print("LATENCY_JSON " + json.dumps(dict(
    t_up=T_UP, t_answer=T_ANSWER, import_s=import_s, prepare_s=prepare_s,
    first_call_s=first_call_s, run_s=first_call_s - covered, warm_s=min(warm),
    warm_times_s=warm, retraced=any(n[kind] > counts[kind] for kind in acc),
    events=counts, not_cached=not_cached, **phases, **globals().get("PEER", {}))))
"""

# The peers' W1: the same frequencies and save times; their build counts as "compile".
PEER_W1 = """
t_build = time.perf_counter()
T1, RTOL, ATOL = $T_W1, $RTOL, $ATOL
ts = np.linspace(0.0, T1, int(round(T1 / 0.02)) + 1)
FREQS = np.arange(1, 13) * 0.25
"""
PEER_PATH = f"import sys\nsys.path.insert(0, {HERE!r})  # _peer_models\nimport numpy as np\n"
TENDAX = "import jax, tendax\nimport numpy as np\n"
CASES = {
    "w1": (TENDAX + "import tendax.string\nfrom tendax.string import StringParams, simulate",
           None, """
T1 = $T_W1
ts = np.linspace(0.0, T1, int(round(T1 / 0.02)) + 1)
FREQS = np.arange(1, 13) * 0.25
def one(f, E):
    sol = simulate(StringParams.human_tendon(E=E), f, T1, ts=ts, rtol=1e-8, atol=1e-10,
                   throw=False)
    return sol.ys, sol.num_steps, sol.result
fn = jax.jit(jax.vmap(one))
def answer(k):
    return jax.block_until_ready(fn(FREQS, np.full(12, 20e6 * (1 + 0.01 * k))))
"""),
    "simulate": (TENDAX + "import tendax.string\nfrom tendax.string import StringParams, "
                 "simulate", None, """
ts = np.linspace(0.0, 10.0, 501)
def answer(k):
    p = StringParams.human_tendon(E=20e6 * (1 + 0.01 * k))
    return jax.block_until_ready(simulate(p, 1.75, 10.0, ts=ts).ys)
"""),
    "fixed_end_contraction": (TENDAX + "import tendax.mtu\nfrom tendax import MuscleParams, "
                              "TendonParams\nfrom tendax.mtu import fixed_end_contraction",
                              None, """
F0 = MuscleParams.cat_soleus().F_max
def answer(k):
    m = MuscleParams.cat_soleus(F_max=F0 * (1 + 0.01 * k))
    res = fixed_end_contraction(m, TendonParams.cat_soleus(), tendon_model="multiscale")
    return jax.block_until_ready(res)
"""),
    "simulate_contraction": (TENDAX + "import tendax.mtu\nfrom tendax.mtu import "
                             "DeGrooteTendon, MuscleTendonUnit, simulate_contraction\n"
                             "from tendax.muscle import DeGrooteParams", None, """
F0 = DeGrooteParams().F_max
def answer(k):
    unit = MuscleTendonUnit(DeGrooteParams(F_max=F0 * (1 + 0.01 * k)), DeGrooteTendon())
    return jax.block_until_ready(simulate_contraction(unit))
"""),
    "stress_strain": (TENDAX + "import tendax.tendon\nfrom tendax import TendonParams\n"
                      "from tendax.tendon import stress_strain", None, """
E0, eps = TendonParams.cat_soleus().E_hat, np.linspace(0.002, 0.06, 200)
def answer(k):
    p = TendonParams.cat_soleus(E_hat=E0 * (1 + 0.01 * k))
    return jax.block_until_ready(stress_strain(p, eps).sigma_t)
"""),
    "fit_string": (TENDAX + "import tendax.calibrate\nfrom tendax import StringParams\n"
                   "from tendax.calibrate import fit_string\nfrom tendax.string import "
                   "simulate", """
ts = np.linspace(0.0, 1.0, 41)  # the record: 1 s at 1.5 Hz, Table-1 truth (E = 20 MPa)
ys = np.asarray(simulate(StringParams(), 1.5, 1.0, ts=ts).ys)
data = {"t": ts, "X1": ys[:, 0], "X2": ys[:, 1]}
""", """
def answer(k):  # from 26, 25, 24, ... MPa
    res = fit_string(data, StringParams(E=26e6 - 1e6 * k), free=("E",), freq=1.5,
                     progress=False)
    return float(res.values[0])
"""),
    "numbalsoda": (PEER_PATH + "import numba, numbalsoda\nfrom numbalsoda import lsoda\n"
                   "import _peer_models as pm", None, PEER_W1 + """
f, _ = pm.numba_cfuncs()  # numba compiles both cfuncs (state, sensitivities) here
PEER = dict(peer_build_s=time.perf_counter() - t_build)
def answer(k):
    for fr in FREQS:
        c = pm.coefficients(fr, E=20e6 * (1 + 0.01 * k))
        lsoda(f.address, np.zeros(4), ts, data=c, rtol=RTOL, atol=ATOL, mxstep=100_000_000)
"""),
    "cvodes": (PEER_PATH + "import casadi as ca\nimport _peer_models as pm", None, PEER_W1 + """
opts = dict(reltol=RTOL, abstol=ATOL, max_num_steps=100_000_000)
F = ca.integrator("F", "cvodes", pm.casadi_dae(), 0.0, ts[1:], opts)
PEER = dict(peer_build_s=time.perf_counter() - t_build)
def answer(k):
    for fr in FREQS:
        F(x0=np.zeros(4), p=[20e6 * (1 + 0.01 * k), pm.TABLE1["eta"], fr])
"""),
}


def child_code(case, t_w1, reps):
    imports, prepare, setup = CASES[case]
    rtol = PEER_RTOL.get(case, 0.0)
    code = (HARNESS.replace("$IMPORTS", imports).replace("$PREPARE", prepare or "pass")
            .replace("$SETUP", setup).replace("$REPS", str(reps)))
    return (code.replace("$T_W1", repr(float(t_w1))).replace("$RTOL", repr(rtol))
            .replace("$ATOL", repr(rtol * ATOL_SCALE)))


def child_env(cache_dir):
    """The parent's environment with the cache in `cache_dir` (None: turned off)."""
    drop = ("JAX_COMPILATION_CACHE_DIR", "TENDAX_NO_COMPILE_CACHE")  # tendax keeps a user's
    env = {k: v for k, v in os.environ.items() if k not in drop}     # own cache folder
    return env | ({"TENDAX_NO_COMPILE_CACHE": "1"} if cache_dir is None
                  else {"TENDAX_CACHE_DIR": cache_dir})


def run_child(case, cache, env, t_w1, reps):
    """One fresh interpreter; its row (or one with an `error`)."""
    t_launch = time.time()
    proc = subprocess.run([sys.executable, "-c", child_code(case, t_w1, reps)], env=env,
                          capture_output=True, text=True, cwd=os.path.dirname(HERE))
    row = dict(case=case, cache=cache, process_s=time.time() - t_launch)
    line = [x for x in proc.stdout.splitlines() if x.startswith("LATENCY_JSON ")]
    if proc.returncode or not line:
        return row | dict(error=(proc.stderr or proc.stdout)[-2000:])
    out = json.loads(line[-1].split(" ", 1)[1])
    if "peer_build_s" in out:  # no jax events: the peer's build is its compile
        out.update(trace=None, lower=None, compile=out["peer_build_s"], retraced=None,
                   run_s=out["first_call_s"] - out["peer_build_s"])
    return row | out | dict(total_s=out["t_answer"] - t_launch,
                            python_start_s=out["t_up"] - t_launch)


def run_cli(case, cache, env, quick):
    """`tendax string sweep --out <tmp>`, the whole command timed from the parent."""
    exe = shutil.which("tendax")
    cmd = ([exe] if exe else [sys.executable, "-m", "tendax"]) + ["string", "sweep"]
    with tempfile.TemporaryDirectory(prefix="tendax-latency-out-") as out:
        args = ["--out", out] + CLI_VARIANTS[case]
        args += ["--periods", "3", "--transient", "1"] if quick else []
        t0 = time.perf_counter()
        proc = subprocess.run(cmd + args, env=env, capture_output=True, text=True)
        row = dict(case=case, cache=cache, args=args[2:], total_s=time.perf_counter() - t0)
    return row | (dict(error=proc.stderr[-2000:]) if proc.returncode else {})


def report(row):
    what = f"ERROR {row['error'][-300:]}" if "error" in row else f"total {row['total_s']:.2f} s"
    print(f"  {row['case']:38s} {row['cache'] or '-':5s} {what}", flush=True)
    return row


def peer_available(name):
    mods = {"numbalsoda": "import numba, numbalsoda", "cvodes": "import casadi"}[name]
    return subprocess.run([sys.executable, "-c", mods], capture_output=True).returncode == 0


def ratios(rows):
    """W1's first answer over each peer's; each warm-cache first answer over its warm call."""
    ok = {(r["case"], r["cache"]): r for r in rows if "error" not in r}
    out = {f"w1 ({c}) / {p} first answer": ok["w1", c]["total_s"] / ok[p, None]["total_s"]
           for c in ("cold", "warm", "off") for p in PEER_RTOL
           if ("w1", c) in ok and (p, None) in ok}
    out |= {f"{case} ({cache or '-'}) first answer / warm call": r["total_s"] / r["warm_s"]
            for (case, cache), r in ok.items() if cache != "cold" and r.get("warm_s")}
    return out


def make_table(res):
    keys = ("import_s", "trace", "lower", "compile", "run_s", "warm_s", "retraced")
    rows = [[r["case"], r["cache"] or "-", r["total_s"]]
            + (["error"] + ["-"] * 6 if "error" in r else
               ["-" if r.get(k) is None else r[k] for k in keys]) for r in res["rows"]]
    return "".join(
        [f"### Cold-start latency{' (quick)' if res['quick'] else ''}\n\n",
         f"Load average {res['load_average_start']} at the start, "
         f"{res['load_average_end']} at the end, on {os.cpu_count()} shared cores. W1: "
         f"12 frequencies x {res['t_w1']:g} s. Times in s; warm: best of {res['reps']} "
         "later calls in the same process.\n\n",
         markdown_table(["case", "cache", "total (s)", "import", "trace", "lower",
                         "compile", "run", "warm (s)", "retraced"], rows), "\n"]
        + [f"- {k}: {v:.3g}\n" for k, v in res["ratios"].items()]
        + [f"- note: {note}\n" for note in res["notes"]])


def main(argv=None):
    ap = argparse.ArgumentParser(description="Cold-start latency (first answer) of tendax, "
                                 "and of numbalsoda and casadi CVODES on W1.")
    ap.add_argument("--quick", action="store_true", help="W1 over 3 s, fewer cases")
    ap.add_argument("--cases", default=None, help=f"comma-separated subset of {ALL_CASES}")
    ap.add_argument("--reps", type=int, default=3, help="warm calls (best of N)")
    ap.add_argument("--no-cache", action="store_true",
                    help="one run per case with TENDAX_NO_COMPILE_CACHE=1")
    ap.add_argument("--peers", default="numbalsoda,cvodes",
                    help="peers run on W1 when w1 is a case ('none': no peers)")
    ap.add_argument("--out", default=None, help="results name (default latency[_quick])")
    args = ap.parse_args(argv)
    cases = args.cases.split(",") if args.cases else list(QUICK_CASES if args.quick
                                                          else ALL_CASES)
    if set(cases) - set(ALL_CASES):
        ap.error(f"unknown case(s): {sorted(set(cases) - set(ALL_CASES))}")
    peers = [] if args.peers == "none" or "w1" not in cases else args.peers.split(",")
    if set(peers) - set(PEER_RTOL):
        ap.error(f"unknown peer(s): {sorted(set(peers) - set(PEER_RTOL))}")
    t_w1 = 3.0 if args.quick else 60.0
    res = dict(quick=args.quick, t_w1=t_w1, reps=args.reps, cases=cases, peers=peers,
               peer_rtol=PEER_RTOL, atol_scale=ATOL_SCALE, notes=[],
               load_average_start=load_average())
    print(f"latency: cases {cases}, peers {peers}, load {load_average()}", flush=True)

    rows = []
    runs = [v for c in cases for v in (CLI_VARIANTS if c == "cli_sweep" else [c])]
    for case in runs:  # a fresh cache folder per case; "warm" reuses what "cold" wrote
        with tempfile.TemporaryDirectory(prefix="tendax-latency-cache-") as tmp:
            for cache in ["off"] if args.no_cache else ["cold", "warm"]:
                env = child_env(None if cache == "off" else tmp)
                rows.append(report(run_cli(case, cache, env, args.quick) if case in
                                   CLI_VARIANTS else run_child(case, cache, env, t_w1,
                                                               args.reps)))
                if rows[-1].get("not_cached") and cache == "warm":
                    res["notes"].append(f"{case}: programs JAX did not store: "
                                        f"{rows[-1]['not_cached']}")
    for peer in peers:
        if peer_available(peer):
            rows.append(report(run_child(peer, None, dict(os.environ), t_w1, args.reps)))
        else:
            res["notes"].append(f"{peer}: not importable here; row skipped")
            print("  " + res["notes"][-1], flush=True)

    res.update(rows=rows, ratios=ratios(rows), load_average_end=load_average())
    name = args.out or ("latency_quick" if args.quick else "latency")
    table = make_table(res)
    write_results(name, res, table)
    print(table)
    print(f"wrote {RESULTS_DIR / name}.json")


if __name__ == "__main__":
    main()
