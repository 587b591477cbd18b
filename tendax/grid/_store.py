"""The zarr store of a grid: layout, size estimate, checks, chunk-by-chunk writes.

Layout (zarr v3 group, a directory): one array per `Output`, shape `(n, *shape)`,
chunked `(chunk_size, ...)` along the member axis in **run order** (members sorted by
expected cost), so run chunk `k` is exactly zarr chunk `k` of every array and is
written by whoever runs it, independently of the others; `order` `(n,)` gives the
flat grid index (C order over the axes) of each run position; `done` `(n,)` marks the
members whose outputs are written (set after them, so a kill in between only reruns
the chunk). The group attribute `tendax_grid` holds the grid definition (model,
settings, axes, base parameters, chunk size, format), checked on resume. zarr writes
every chunk file through a temporary file and a rename (a kill never leaves a torn
chunk); the temporary `*.partial` files a kill leaves are removed on the next open.
"""

from __future__ import annotations

import errno
import json
import math
import os
import pathlib
import shutil
import uuid

import numpy as np

FORMAT = 2
ATTR = "tendax_grid"
ORDER_CHUNK = 1 << 16
_BASE_MEMORY = 600 * 2**20  # the driver's jax/tendax import and compiled solve


def what_to_do(path) -> str:
    return (f"Remove {os.fspath(path)!r} (or pass resume=False / --restart if it is a "
            "tendax grid store), or choose another out.")


def canonical(obj):
    """`obj` as it reads back from JSON (tuples as lists), for comparisons."""
    return json.loads(json.dumps(obj))


#: Allocation unit of a file or directory on disk (ext4, xfs, tmpfs, APFS: 4 KiB): the
#: store-size bound rounds every file up to it and counts every directory as one.
BLOCK = 4096
#: Bytes of an array's metadata file (`zarr.json`: shape, chunks, codecs; ~0.6 KB).
_METADATA = BLOCK


def _blocks(nbytes: int) -> int:
    return -(-nbytes // BLOCK) * BLOCK


def _chunk_file_bytes(data: int) -> int:
    """Bound of a chunk file of `data` raw bytes: zarr v3's default codecs end in zstd,
    whose output is at most `ZSTD_compressBound` (zstd.h: n + n/256 + (128 KiB - n)/2048
    below 128 KiB) plus its frame header (<= 18 bytes). Measured on random bytes: 9 bytes
    + 3 per 128 KiB block."""
    small = ((128 << 10) - data) >> 11 if data < (128 << 10) else 0
    return data + (data >> 8) + small + 18


def _group_metadata_bytes(definition: dict | None) -> int:
    """Bound of the group's `zarr.json`, which holds the grid definition in its
    attributes as zarr writes it (indented 2, one axis value per line: ~30 bytes a
    value, so 10^4 axis values are ~300 KB); 4 KiB without a definition."""
    if definition is None:
        return BLOCK
    text = json.dumps({"attributes": {ATTR: definition}}, indent=2)
    return _blocks(len(text.encode()) + 512)  # + zarr's own keys


def _array_bytes(n: int, chunk: int, shape: tuple, itemsize: int) -> tuple[int, int]:
    """`(bytes on disk, files)` bound of one zarr v3 array of `n` members in chunks of
    `chunk`: every chunk stored whole (zarr v3 keeps edge chunks full size), rounded
    up to `BLOCK`, in a directory per leading key (`c/k/0/...`: `len(shape)` levels),
    plus the array's directory, its `c/` directory and its metadata file."""
    n_chunks = -(-n // chunk)
    data = chunk * int(np.prod(shape, dtype=np.int64)) * itemsize
    per_chunk = _blocks(_chunk_file_bytes(data)) + len(shape) * BLOCK
    return n_chunks * per_chunk + 2 * BLOCK + _METADATA, n_chunks + 1


def estimate(model, n: int, chunk_size: int, definition: dict | None = None) -> dict:
    """Store size (an upper bound), file count and memory of a grid run.

    The store bound takes every chunk whole at zstd's bound of its size (numbers that
    do not compress grow by at most that), every file rounded up to a `BLOCK`, every
    directory as one, and the group's metadata with the grid `definition` (its axis
    values):
    with small chunks the file overhead, not the data, is most of a store (100 chunks
    of 2 linear-tendon members: 1.6 MB on disk for 10 KB of numbers).
    The driver holds the expected cost and the run order of every member (float64
    and int64) and the argsort's temporary, plus one chunk's inputs and outputs; a
    worker (or the driver, in-process) one chunk's solve, bounded by XLA's buffers
    for `chunk_size` members of a few hundred steps' state (a rough bound: compile
    one chunk with `tendax.grid.compile_chunk` for XLA's own figure).
    """
    per_member = sum(o.nbytes for o in model.outputs) + 1 + 8  # + done + order
    n_chunks = -(-n // chunk_size)
    arrays = [_array_bytes(n, chunk_size, o.shape, np.dtype(o.dtype).itemsize)
              for o in model.outputs]
    arrays.append(_array_bytes(n, chunk_size, (), 1))  # done
    oc = min(chunk_size * max(1, ORDER_CHUNK // chunk_size), max(n, 1))
    arrays.append(_array_bytes(n, oc, (), 8))  # order
    # the group: its directory and its zarr.json (the definition)
    store_bytes = sum(b for b, _ in arrays) + BLOCK + _group_metadata_bytes(definition)
    files = sum(f for _, f in arrays) + 1
    chunk_bytes = chunk_size * (per_member * 64 + 4096)
    return {
        "members": n, "chunks": n_chunks, "store_bytes": store_bytes,
        "files": files, "driver_bytes": 32 * n + _BASE_MEMORY + chunk_bytes,
        "chunk_bytes": chunk_bytes,
    }


def _gib(b) -> str:
    return f"{b / 2**30:.3g} GiB"


def _available_memory() -> int:
    import psutil

    return int(psutil.virtual_memory().available)


def check_memory(est: dict, *, in_process: bool) -> None:
    """Refuse a run whose driver would not fit in the available memory."""
    need = est["driver_bytes"]
    avail = _available_memory()
    if need > avail:
        raise ValueError(
            f"grid of {est['members']:,} members needs ~{_gib(need)} of memory on the "
            f"driver (run order and cost of every member, one chunk"
            f"{' solve' if in_process else ''}), more than the {_gib(avail)} available. "
            "Split the grid (fewer axis values per run) or run it on a larger machine."
        )


def check_disk(path, est: dict, fraction: float = 1.0) -> None:
    """Refuse a run whose store would not fit on the disk of `path` (bytes and files)."""
    target = pathlib.Path(path)
    probe = target if target.exists() else target.parent
    usage = shutil.disk_usage(probe)
    need = int(est["store_bytes"] * fraction)
    if need > usage.free:
        raise ValueError(
            f"grid store {os.fspath(path)!r} needs up to {_gib(need)} (uncompressed, "
            f"with its files' overhead, {est['members']:,} members), more than the "
            f"{_gib(usage.free)} free on its disk. Free space, choose another out, or "
            "split the grid."
        )
    st = os.statvfs(probe)
    files = int(est["files"] * fraction)
    if st.f_files and files > st.f_favail:
        raise ValueError(
            f"grid store {os.fspath(path)!r} needs ~{files:,} files ({est['chunks']:,} "
            f"chunks), more than the {st.f_favail:,} free inodes of "
            "its disk. Raise chunk_size (--chunk) or split the grid."
        )


def check_writable(directory) -> None:
    """Write and remove a probe file in `directory`: fail before the first chunk."""
    probe = pathlib.Path(directory) / f".tendax-probe-{uuid.uuid4().hex}"
    try:
        probe.write_bytes(b"0")
        probe.unlink()
    except OSError as err:
        if err.errno == errno.ENOSPC:
            raise disk_error(err, directory, "checking it is writable") from err
        raise ValueError(
            f"cannot write in {os.fspath(directory)!r} ({err.strerror or err}): choose a "
            "writable out (or fix the permissions); nothing was computed."
        ) from err


def remove_partials(path) -> int:
    """Remove the `*.partial` temporary files a killed writer left in the store."""
    count = 0
    for f in pathlib.Path(path).rglob("*.partial"):
        f.unlink(missing_ok=True)
        count += 1
    return count


def create(store, model, axes: dict, definition: dict, order: np.ndarray, chunk_size: int):
    """Create the group, its arrays and attributes in `store` (a path or zarr store)."""
    import zarr

    n = order.size
    g = zarr.create_group(store=store, overwrite=True)
    for o in model.outputs:
        g.create_array(o.name, shape=(n, *o.shape), chunks=(chunk_size, *o.shape),
                       dtype=o.dtype, fill_value=o.fill, dimension_names=None)
    g.create_array("done", shape=(n,), chunks=(chunk_size,), dtype="bool", fill_value=False)
    oc = chunk_size * max(1, ORDER_CHUNK // chunk_size)
    g.create_array("order", shape=(n,), chunks=(min(oc, n),), dtype="int64", fill_value=-1)
    g["order"][:] = order
    # Written last: a store without the definition is unfinished (refused on resume).
    g.attrs[ATTR] = definition
    return g


def create_on_disk(path, model, axes, definition, order, chunk_size):
    """Create the store in a temporary directory beside `path`, then rename it there:
    a kill during creation leaves no half store at `path`.

    **Raises:** `FileExistsError` when another driver renamed its store to `path`
    first (the caller joins it as a resume); `ValueError` for a full or read-only disk.
    """
    path = pathlib.Path(path)
    for stale in path.parent.glob(f".{path.name}.creating-*"):
        # `.creating-<pid>-<token>` (a token, so that two threads of one process differ)
        owner = stale.name.rsplit(".creating-", 1)[-1].split("-")[0]
        if not _alive(int(owner) if owner.isdigit() else 0):
            shutil.rmtree(stale, ignore_errors=True)
    tmp = path.parent / f".{path.name}.creating-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        create(str(tmp), model, axes, definition, order, chunk_size)
        os.rename(tmp, path)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        if err.errno in (errno.ENOTEMPTY, errno.EEXIST):
            # Another driver created the store between our check and our rename.
            raise FileExistsError(errno.EEXIST, "created by another driver", str(path)) \
                from err
        raise disk_error(err, path, "creating the store") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return open_checked(path, mode="r+")


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def disk_error(err: OSError, path, doing: str) -> Exception:
    if err.errno == errno.ENOSPC:
        return ValueError(
            f"no space left on the disk of {os.fspath(path)!r} while {doing}: free space "
            "and rerun the same call to resume (the chunks written so far are kept)."
        )
    if err.errno in (errno.EACCES, errno.EROFS, errno.EPERM):
        return ValueError(f"cannot write {os.fspath(path)!r} while {doing} "
                          f"({err.strerror}): choose a writable out.")
    return err


def is_grid_store(path) -> bool:
    """Whether `path` is a directory whose zarr group carries a tendax grid definition."""
    meta = pathlib.Path(path) / "zarr.json"
    try:
        return ATTR in json.loads(meta.read_text()).get("attributes", {})
    except (OSError, ValueError, AttributeError):
        return False


def open_checked(path, *, mode: str = "r", definition: dict | None = None):
    """Open and check a grid store; `definition`: refuse another grid's store.

    **Raises:** `ValueError` naming `path` and what to do when it is not a directory,
    not a zarr group, lacks the grid definition or an array (a foreign, truncated or
    unfinished store), or holds another grid or other settings.
    """
    import zarr

    p = pathlib.Path(path)
    if not p.is_dir():
        raise ValueError(
            f"{os.fspath(path)!r} is {'a file' if p.exists() else 'missing'}, not a "
            f"tendax grid store (a zarr directory). {what_to_do(path)}"
        )
    try:
        g = zarr.open_group(store=str(p), mode=mode)
        d = g.attrs.get(ATTR)
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise KeyError(f"no {ATTR!r} attribute of format {FORMAT}")
        n = math.prod(len(v) for v in d["axes"].values())
        for name, shape in [("done", []), ("order", []), *d["outputs"].items()]:
            if tuple(g[name].shape) != (n, *shape):
                raise KeyError(f"array {name!r} has shape {g[name].shape}")
    except Exception as err:  # zarr raises many types for a damaged store
        raise ValueError(
            f"{os.fspath(path)!r} is not a readable tendax grid store "
            f"({type(err).__name__}: {err}). {what_to_do(path)}"
        ) from err
    if definition is not None:
        old, new = canonical(d), canonical(definition)
        # output_info (units, descriptions) follows from the model and its settings,
        # which are compared: a store written by an older tendax still resumes.
        diff = [k for k in new if k != "output_info" and old.get(k) != new[k]]
        if diff:
            raise ValueError(
                f"{os.fspath(path)!r} holds a different grid or other settings (differs in: "
                f"{', '.join(diff)}). Pass resume=False (CLI: --restart) to overwrite it, or "
                "choose another out."
            )
    return g


def read_done(g, path) -> np.ndarray:
    try:
        return np.asarray(g["done"][:], dtype=bool)
    except Exception as err:
        raise ValueError(
            f"the done mask of {os.fspath(path)!r} is unreadable ({type(err).__name__}: "
            f"{err}): the store is damaged. {what_to_do(path)}"
        ) from err
