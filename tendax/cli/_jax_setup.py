"""JAX settings of a `tendax` command, applied after parsing and before jax starts.

- CPU devices: `--devices N` (default `os.cpu_count()`) sets `jax_num_cpu_devices`, so
  `tendax.string.sweep` splits its members over N devices (one core each;
  `docs/performance.md#several-cpu-devices`).
- Persistent compilation cache: as for every library user (`tendax._internal._cache`),
  compiled programs are stored under `~/.cache/tendax/jax` (`TENDAX_CACHE_DIR` moves
  it, `TENDAX_NO_COMPILE_CACHE=1` turns it off), so a rerun with the same shapes and
  settings skips the compile. The solves are callback-free (their result codes are
  checked on the host), so they can be stored; the progress bar of a solve is a host
  callback, so a solve shown with a bar is compiled anew (`--no-progress` caches it).

Both only take effect in a fresh process (jax not yet imported), i.e. the `tendax`
console script; `tendax.cli.main` called from Python leaves jax as it is.
"""

from __future__ import annotations

import os
import sys


def configure(devices: int | None) -> dict:
    """Apply the command's jax settings if jax has not started in this process.

    **Arguments:** `devices`: CPU devices for jax (None: leave jax's default).

    **Returns:** what was set (empty when jax was already imported).
    """
    if "jax" in sys.modules:
        return {}
    done = {}
    import jax

    from .._internal import _cache

    if devices is not None:
        jax.config.update("jax_num_cpu_devices", int(devices))
        done["jax_num_cpu_devices"] = int(devices)
    folder = _cache.configure()
    if folder is not None:
        done["jax_compilation_cache_dir"] = folder
    return done


def _positive_int(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def add_devices_option(parser) -> None:
    """`--devices N`: CPU devices the batched solve is split over."""
    parser.add_argument(
        "--devices",
        type=_positive_int,
        default=os.cpu_count() or 1,
        help="JAX CPU devices (one per core) over which the batched solve's members are "
        "split, one lock-step block each (1: one vmapped solve)",
    )
