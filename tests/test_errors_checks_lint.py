"""Every `check_*` of a value keeps its result, so the guard of a traced value is used.

A check returns its input, guarded by `eqx.error_if` when it is traced (inside the
caller's `jit`/`vmap`/`grad`); a call whose result is dropped checks concrete values
only, and a bad traced value passes silently (a zero frequency under `jax.jit` once gave
finite numbers). This walks the syntax tree of `tendax/` and fails on a dropped result
outside the places listed below, where the values are concrete by construction.
"""

from __future__ import annotations

import ast

from helpers import ROOT

GUARDS = {"check_positive", "check_finite", "check_nonnegative"}
#: (file, function): why a dropped result is right there.
CONCRETE_ONLY = {
    ("tendax/string/_lyapunov.py", "_check_sweep_args"): "NumPy inputs (np.asarray first)",
    ("tendax/mtu/_contraction.py", "check_dampers"): "runs only when both are concrete",
    ("tendax/mtu/_paths.py", "__init__"): "inside `if is_concrete(...)`",
    ("tendax/muscle/_activation.py", "__init__"): "inside `if is_concrete(...)`",
    ("tendax/dynamics/_lyapunov.py", "lyapunov_spectrum"): "inside `if all(is_concrete(...))`",
    ("tendax/cli/_lyapunov.py", "run_lyapunov"): "parsed command-line arguments",
    ("tendax/grid/_spec.py", "check_axes"): "a grid's axes: NumPy values on the host",
    ("tendax/grid/_spec.py", "string_model"): "a grid's settings: Python numbers",
    ("tendax/grid/_spec.py", "tendon_model"): "a grid's settings: Python numbers",
    ("tendax/grid/_spec.py", "mtu_model"): "a grid's settings: Python numbers",
}
#: Methods where a dropped result is the only option: a Module's `__check_init__` cannot
#: replace its fields, so it refuses concrete bad values (a traced command or path is
#: not checked there).
CHECK_INIT = "__check_init__"


def _dropped(path):
    tree = ast.parse(path.read_text())
    found = []
    for func in ast.walk(tree):
        if not isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(func):
            if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)
                    and getattr(node.value.func, "id", None) in GUARDS):
                found.append((func.name, node.lineno))
    return found


def test_no_check_result_is_dropped():
    bad = []
    for path in sorted((ROOT / "tendax").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for func, line in _dropped(path):
            if (rel, func) not in CONCRETE_ONLY and func != CHECK_INIT:
                bad.append(f"{rel}:{line} in {func}()")
    assert not bad, "check_* result dropped (assign it: x = check_positive('x', x)):\n" + (
        "\n".join(bad))


def test_the_lint_sees_a_dropped_check(tmp_path):
    sample = tmp_path / "m.py"
    sample.write_text("def f(x):\n    check_positive('x', x)\n    return x\n")
    assert _dropped(sample) == [("f", 2)]
