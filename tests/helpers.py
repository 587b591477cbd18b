"""Shared test helpers: finite differences, notebook and Markdown-example execution,
tolerances."""

from __future__ import annotations

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def central_difference(fn, x: float, rel_step: float = 1e-5, abs_step: float = 0.0):
    """Central finite difference of a scalar function of one scalar."""
    h = max(abs(x) * rel_step, abs_step) or rel_step
    return (fn(x + h) - fn(x - h)) / (2 * h)


def assert_grad_matches_fd(fn, values: dict, grad: dict, *, rel_step: float = 1e-4,
                           rtol: float = 1e-5):
    """Each entry of `grad` (of the scalar `fn` of the dict `values`) against a central
    difference with relative step `rel_step`, to `rtol`."""
    for k, v in values.items():
        h = rel_step * v
        fd = (float(fn(values | {k: v + h})) - float(fn(values | {k: v - h}))) / (2 * h)
        np.testing.assert_allclose(float(grad[k]), fd, rtol=rtol, err_msg=k)


def assert_close_rel(actual, expected, rtol: float, what: str = ""):
    """Assert `|actual - expected| <= rtol * max(|expected|)` with a readable message."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = np.max(np.abs(expected))
    err = np.max(np.abs(actual - expected)) / scale
    assert err <= rtol, f"{what}: relative error {err:.3e} > {rtol:.1e}"


def run_notebook(name: str, timeout: int = 600):
    """Execute `notebooks/<name>` top to bottom with nbclient; fail on any error."""
    import nbclient
    import nbformat

    path = ROOT / "notebooks" / name
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
    )
    client.execute()
    return nb


def string_reference(params, freq: float, t1: float, ts, *, rtol=1e-11, atol=1e-13,
                     y0=None, forcing="additive"):
    """Independent scipy reference for the string model [P14, eq. 17].

    Written from MODELS.md §1 directly (numpy, not tendax's vector field), integrated
    with `solve_ivp(method="Radau")` and the analytic Jacobian.
    """
    from scipy.integrate import solve_ivp

    d_T, L, M, rho, E, eta, Z = (float(getattr(params, k)) for k in
                                  ("d_T", "L", "M", "rho", "E", "eta", "Z"))
    A = np.pi * d_T**2 / 4
    W = np.pi**2 / (4 * L)
    wn2 = E * A / (L * M)
    beta = eta * d_T * L / (rho * A)
    alpha = np.pi**2 * E / (rho * L**3)
    w = 2 * np.pi * freq

    def fun(t, y):
        x1, x2, x3, x4 = y
        z0 = Z * np.cos(w * t)
        if forcing == "additive":
            a3 = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * z0
        else:
            a3 = -beta * x3 - alpha * (z0 + x2 + W * x1**2) * x1
        return [x3, x4, a3, -wn2 * x2 - wn2 * W * x1**2]

    def jac(t, y):
        x1, x2, x3, x4 = y
        if forcing == "additive":
            d31, d32 = -alpha * x2 - 3 * alpha * W * x1**2, -alpha * x1
        else:
            z0 = Z * np.cos(w * t)
            d31, d32 = -alpha * (z0 + x2 + 3 * W * x1**2), -alpha * x1
        return [[0, 0, 1, 0], [0, 0, 0, 1], [d31, d32, -beta, 0], [-2 * wn2 * W * x1, -wn2, 0, 0]]

    y0 = np.zeros(4) if y0 is None else np.asarray(y0, dtype=float)
    sol = solve_ivp(fun, (0.0, t1), y0, method="Radau", t_eval=np.asarray(ts), rtol=rtol,
                    atol=atol, jac=jac)
    assert sol.success, sol.message
    return sol.y.T


def opensim_one_muscle(osim, name: str, setup=None, cls: str = "DeGrooteFregly2016Muscle"):
    """An OpenSim model: ground -> slider -> one body, pulled by one muscle `name` of
    OpenSim class `cls` from the origin to the body 0.3 m along x (so the MTU length is
    `0.3 m + x`). `setup(muscle)` sets properties before the muscle is added; returns
    `(model, muscle)` with connections finalized."""
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    model.addJoint(osim.SliderJoint("j", model.getGround(), body))
    muscle = getattr(osim, cls)()
    muscle.setName(name)
    if setup is not None:
        setup(muscle)
    muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("i", body, osim.Vec3(0.3, 0, 0))
    model.addForce(muscle)
    model.finalizeConnections()
    return model, muscle


class CompileEvents:
    """Counts of JAX traces and XLA compiles (`jax.monitoring` duration events).

    Use as `with CompileEvents() as ev: f()`, then `ev.traces`, `ev.compiles`: a call
    that reuses its compiled program adds neither (tracing fires
    `/jax/core/compile/jaxpr_trace_duration`, compiling
    `/jax/core/compile/backend_compile_duration`).
    """

    _counts = {"traces": 0, "compiles": 0}
    _registered = False

    @classmethod
    def _listen(cls, event: str, duration: float, **_) -> None:
        if event == "/jax/core/compile/jaxpr_trace_duration":
            cls._counts["traces"] += 1
        elif event == "/jax/core/compile/backend_compile_duration":
            cls._counts["compiles"] += 1

    def __enter__(self):
        import jax

        if not CompileEvents._registered:
            jax.monitoring.register_event_duration_secs_listener(CompileEvents._listen)
            CompileEvents._registered = True
        self._start = dict(CompileEvents._counts)
        return self

    def __exit__(self, *exc):
        self.traces = CompileEvents._counts["traces"] - self._start["traces"]
        self.compiles = CompileEvents._counts["compiles"] - self._start["compiles"]
        return False


_FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
_NOT_RUN = re.compile(r"<!--\s*not run:\s*(\S.*?)\s*-->\s*$")


def python_blocks(text: str, *, runnable_only: bool = False) -> list[tuple[int, str]]:
    """`(line, code)` of every ```python block of Markdown `text`, in order (line:
    1-based, of the first code line). `runnable_only`: leave out a block whose previous
    line is `<!-- not run: <reason> -->` (e.g. one that needs a cluster)."""
    out = []
    for m in _FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        if runnable_only and _NOT_RUN.search(before):
            continue
        out.append((text.count("\n", 0, m.start()) + 2, m[1]))
    return out


def run_python_blocks(blocks, label: str, tmp_path, timeout: int = 900):
    """Run `blocks` (from `python_blocks`) in order as one script in one fresh
    interpreter, with an empty working directory; `(returncode, stderr)`. The script
    names each block on stderr before running it, so a failure points at its line."""
    import os
    import subprocess
    import sys

    parts = ["import sys"]
    for k, (line, code) in enumerate(blocks, 1):
        parts.append(f"print('{label} block {k} (line {line})', file=sys.stderr, flush=True)")
        parts.append(code)
    script = tmp_path / "blocks.py"
    script.write_text("\n".join(parts), encoding="utf-8")
    work = tmp_path / "work"
    work.mkdir()
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=work, capture_output=True, text=True,
        timeout=timeout, env={**os.environ, "MPLBACKEND": "Agg"},
    )
    return proc.returncode, proc.stderr


def opensim_prescribed_rig(osim, muscle, function, *, excitation=1.0, default=None):
    """An OpenSim slider rig: ground -> slider -> one body, pulled by `muscle` (already
    configured, no path points yet) from the origin to the body, so the MTU length is
    the slider coordinate `x`, prescribed to follow `function` (an OpenSim `Function`
    of time); a `PrescribedController` gives the excitation: constant for a number,
    else `excitation` (an OpenSim `Function` of time). `default`: the coordinate's
    default value. Returns the model with connections finalized."""
    model = osim.Model()
    model.setName("one_muscle")
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), body)
    model.addJoint(joint)
    coord = joint.updCoordinate()
    coord.setName("x")
    coord.setRangeMin(-10.0)
    coord.setRangeMax(10.0)
    coord.setPrescribedFunction(function)
    if default is not None:
        coord.setDefaultValue(float(default))
    coord.setDefaultIsPrescribed(True)
    muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("i", body, osim.Vec3(0))
    model.addForce(muscle)
    ctrl = osim.PrescribedController()
    ctrl.addActuator(muscle)
    if isinstance(excitation, int | float):
        excitation = osim.Constant(float(excitation))
    ctrl.prescribeControlForActuator(muscle.getName(), excitation)
    model.addController(ctrl)
    model.finalizeConnections()
    return model


def opensim_record(osim, model, muscle, fiber_length, times, outputs, *, accuracy=1e-9):
    """Integrate a rig of `opensim_prescribed_rig` with `opensim.Manager` (`accuracy`)
    from OpenSim's muscle equilibrium with the fiber set to `fiber_length` (tendax's
    start, so both integrate from one state; None: OpenSim's own equilibrium),
    recording `outputs(state)` (a tuple of numbers) at `times`. Returns `(OpenSim's
    equilibrium fiber length, array (n_outputs, len(times)))`. The one OpenSim record
    loop of the tests and the OpenSim benchmarks."""
    state = model.initSystem()
    model.equilibrateMuscles(state)
    l_f0 = muscle.getFiberLength(state)
    if fiber_length is not None:
        muscle.setFiberLength(state, float(fiber_length))
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(accuracy)
    manager.initialize(state)
    out = []
    for t in times:
        if t > 0:
            state = manager.integrate(float(t))
        model.realizeDynamics(state)
        out.append(outputs(state))
    return l_f0, np.array(out).T


def result_codes(codes):
    """A batched `diffrax.RESULTS` of the shape of `codes`: 0 successful, 1 max steps
    reached (for result types built by hand)."""
    import diffrax
    import jax
    import jax.numpy as jnp

    items = {0: diffrax.RESULTS.successful, 1: diffrax.RESULTS.max_steps_reached}
    flat = [items[int(c)] for c in np.ravel(codes)]
    stacked = jax.tree.map(lambda *v: jnp.stack(v), *flat)
    return jax.tree.map(lambda v: v.reshape(np.shape(codes)), stacked)
