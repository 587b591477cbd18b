"""JAX's persistent compilation cache for tendax, on by default.

A first call of a tendax solve spends seconds tracing and compiling; the compiled
program is the same in the next process. `configure()` (run by `import tendax.<model>`)
therefore points JAX's persistent compilation cache at a user-level folder, so a
rerun of a script, a restarted notebook kernel or the next `tendax` command reads the
program instead of compiling it:

- folder: `$TENDAX_CACHE_DIR/jax`, default `~/.cache/tendax/jax`;
- opt out: `TENDAX_NO_COMPILE_CACHE=1` (any value but empty or `0`);
- a cache you configured yourself (`jax_compilation_cache_dir` set before tendax is
  imported, e.g. by `JAX_COMPILATION_CACHE_DIR`) is left as it is;
- two processes may share the folder: the size cap `MAX_CACHE_BYTES` turns on JAX's
  file lock around every read and write (and evicts the least recently used
  programs beyond it).

Only programs without host callbacks can be stored; tendax's solves are
callback-free when their result is checked on the host (`runtime_checks`).
"""

from __future__ import annotations

import os
import pathlib

import jax

NO_CACHE_ENV = "TENDAX_NO_COMPILE_CACHE"
CACHE_DIR_ENV = "TENDAX_CACHE_DIR"
#: Upper bound of the cache folder (bytes); beyond it JAX evicts the least recently
#: used programs. A solve's program is 0.5-5 MB.
MAX_CACHE_BYTES = 2 * 1024**3
#: Programs compiling faster than this are not stored (s; JAX's default is 1 s). A
#: cache read costs milliseconds, so storing the 0.1-1 s programs (the small solves
#: and their helpers) pays; the many tiny jitted helpers below it would not.
MIN_COMPILE_SECS = 0.1


def cache_dir() -> pathlib.Path | None:
    """The folder of the persistent compilation cache, or None when turned off."""
    if os.environ.get(NO_CACHE_ENV, "").strip() not in ("", "0"):
        return None
    root = os.environ.get(CACHE_DIR_ENV) or pathlib.Path.home() / ".cache" / "tendax"
    return pathlib.Path(root) / "jax"


def configure() -> str | None:
    """Turn on JAX's persistent compilation cache in `cache_dir()` unless configured.

    **Returns:** the cache folder in use (the user's own if one was set), or None when
    the cache is off (`TENDAX_NO_COMPILE_CACHE`) or the folder cannot be created.
    """
    own = jax.config.jax_compilation_cache_dir
    if own:
        return own
    folder = cache_dir()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only home: run without the cache
        return None
    if jax.config.jax_compilation_cache_max_size == -1:
        jax.config.update("jax_compilation_cache_max_size", MAX_CACHE_BYTES)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECS)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    return str(folder)
