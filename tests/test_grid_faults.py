"""Faults of `tendax.grid.run_grid`: kills, signals, dask workers, bad stores, full disks.

Real processes throughout: the driver runs in a forkserver child (tendax imported once
by the server) and is SIGKILLed at random moments; the dask tests use one real
`LocalCluster` of two single-threaded worker processes for the module. The model is
the tendon law's linear bound [M12, eq. 11], analytic, so that compiling costs
nothing; the dask tests add a fixed amount of arithmetic per member (`SPIN`) so that
a chunk lasts long enough for a worker to die in it.
"""

import json
import multiprocessing
import os
import pathlib
import random
import shutil
import signal
import subprocess
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tendax import grid
from tendax.grid._spec import GridModel, Output, tendon_member

MODEL = grid.tendon_model(tendon_model="linear", strains=(-0.01, 0.02, 0.05))
# 8 x 5 x 5 = 200 members in chunks of 2: 100 chunks, ~5 zarr files each, so that
# most of the run is spent writing chunks and the kills land in writes.
AXES = {"E_hat": np.linspace(0.8e9, 1.2e9, 8), "V_f": np.linspace(0.3, 0.7, 5),
        "E_m": np.linspace(0.5e6, 2e6, 5)}
CHUNK = 2
KILLS = 10


def _same(a, b):
    assert a.meta == b.meta
    for name in (*a.outputs, "done", "chunk"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _chunks_written(out):
    done = pathlib.Path(out) / "done" / "c"
    return len(os.listdir(done)) if done.exists() else 0


def _no_leftovers(path):
    path = pathlib.Path(path)
    assert not list(path.rglob("*.partial")), "orphan zarr temporary files"
    assert not list(path.parent.glob(f".{path.name}.creating-*")), "orphan store creation"


@pytest.fixture(scope="module")
def reference():
    return grid.run_grid(MODEL, AXES, chunk_size=CHUNK, progress=False)


def test_linear_law_matches_eq11(reference):
    # k_t = A_t/x_o (V_f E_hat + (1 - V_f) E_m) in tension [M12, eq. 11], matrix only
    # in compression: an independent formula for every member.
    p = MODEL.params
    vf, eh, em = (reference.point(k) for k in ("V_f", "E_hat", "E_m"))
    k_lin = p.A_t / p.x_o * (vf * eh + (1 - vf) * em)
    np.testing.assert_allclose(reference.stiffness[:, 1], k_lin, rtol=1e-14)
    np.testing.assert_allclose(reference.stiffness[:, 0], p.A_t / p.x_o * (1 - vf) * em,
                               rtol=1e-14)
    np.testing.assert_allclose(reference.stress[:, 2], 0.05 * k_lin * p.x_o / p.A_t,
                               rtol=1e-14)
    ds = reference.to_xarray()
    assert ds.stiffness.dims == ("E_hat", "V_f", "E_m", "strain")
    assert ds.strain.attrs["units"] == "-"
    assert ds.E_hat.attrs["units"] == "Pa" and ds.stiffness.attrs["units"] == "N/m"


def test_driver_sigkill_at_random_moments_then_resume_is_bitwise_equal(reference, tmp_path):
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["tendax.grid", "zarr", "tqdm"])
    out = tmp_path / "killed.zarr"
    rng = random.Random(10)
    kw = dict(chunk_size=CHUNK, out=str(out), progress=False)
    interrupted = 0
    for i in range(KILLS):
        proc = ctx.Process(target=grid.run_grid, args=(MODEL, AXES), kwargs=kw)
        proc.start()
        # Kill 0 lands while the store is created or the solve compiled; the others
        # after a random number of further chunks, plus up to 20 ms: in a chunk's
        # solve or in one of its five writes.
        start = _chunks_written(out)
        target = start + (0 if i == 0 else rng.randint(1, 12))
        t0 = time.monotonic()
        while proc.is_alive() and time.monotonic() - t0 < 120 and (
                not out.exists() or _chunks_written(out) < target):
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.02))
        if proc.is_alive():
            os.kill(proc.pid, signal.SIGKILL)
            interrupted += 1
        proc.join()
        if out.exists() and grid.GridResult.load(out).done.all():
            break
    assert interrupted >= KILLS // 2, "the run ended before most kills: lengthen it"
    partial = grid.GridResult.load(out)  # readable after every kill
    assert 0 < partial.done.sum() < partial.size or interrupted < KILLS
    final = grid.run_grid(MODEL, AXES, **kw)
    _same(final, reference)  # nothing lost, duplicated or different
    _no_leftovers(out)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_after_the_chunk_and_says_how_to_resume(reference, tmp_path, signum,
                                                              capsys):
    out = tmp_path / "sig.zarr"
    stopper = threading.Thread(target=_signal_when_started, args=(out, signum))
    stopper.start()
    with pytest.raises(grid.GridInterrupted, match="rerun the same command") as err:
        grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=out, progress=False)
    stopper.join()
    assert signal.Signals(signum).name in str(err.value)
    assert "finishing the current chunk" in capsys.readouterr().err
    partial = grid.GridResult.load(out)
    assert 0 < partial.done.sum() < partial.size
    # Whole chunks only: the stop waited for the chunk's done entries.
    assert partial.done.sum() % CHUNK == 0
    _same(grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=out, progress=False), reference)
    _no_leftovers(out)


def _signal_when_started(out, signum):
    done = pathlib.Path(out) / "done" / "c"
    t0 = time.monotonic()
    while not done.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.002)
    os.kill(os.getpid(), signum)


def test_cli_reports_interrupt_with_exit_code_130(capsys):
    import argparse

    from tendax.cli._grid import run_and_report

    args = argparse.Namespace(scheduler=None, workers=None, out="x.zarr")

    def run(executor):
        raise grid.GridInterrupted("SIGTERM: stopped after a chunk; rerun the same command")

    assert run_and_report(run, args) == 130
    assert "tendax: SIGTERM: stopped" in capsys.readouterr().err


# -- stores that are not ours, damaged, or of another grid ------------------------


def _snapshot(path):
    path = pathlib.Path(path)
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    return {str(p): p.read_bytes() for p in files}


@pytest.fixture
def store(reference, tmp_path):
    out = tmp_path / "g.zarr"
    grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=out, progress=False, max_chunks=3)
    return out


def test_foreign_directory_and_file_are_refused_untouched(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("precious")
    f = tmp_path / "grid.npz"
    np.savez(f, x=np.zeros(3))
    for path, match in ((d, "not a readable tendax grid store"), (f, "is a file")):
        before = _snapshot(path)
        for resume in (True, False):
            with pytest.raises(ValueError, match=match) as err:
                grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=path, resume=resume,
                              progress=False)
            assert str(path) in str(err.value) and "choose another out" in str(err.value)
        assert _snapshot(path) == before


def test_truncated_or_corrupt_store_is_refused_untouched(store):
    meta = store / "zarr.json"
    meta.write_bytes(meta.read_bytes()[:40])  # truncated group metadata
    before = _snapshot(store)
    with pytest.raises(ValueError, match="not a readable tendax grid store"):
        grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=store, progress=False)
    with pytest.raises(ValueError, match="not a readable tendax grid store"):
        grid.GridResult.load(store)
    assert _snapshot(store) == before


def test_corrupt_done_chunk_is_refused(store):
    (store / "done" / "c" / "0").write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="done mask .* unreadable"):
        grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=store, progress=False)


def test_store_of_another_grid_or_settings_is_refused(store):
    before = _snapshot(store)
    other = grid.tendon_model(tendon_model="linear", strains=(0.02,))
    for model, axes, cs in ((MODEL, {**AXES, "E_m": AXES["E_m"][:4]}, CHUNK),
                            (other, AXES, CHUNK), (MODEL, AXES, 4)):
        with pytest.raises(ValueError, match="different grid or other settings"):
            grid.run_grid(model, axes, chunk_size=cs, out=store, progress=False)
    assert _snapshot(store) == before


def test_issue_example_is_refused_by_its_estimate(tmp_path):
    # 3751 x 4501 x 4 = 67.5 M members at chunk 4: ~17 M chunks of every array. Refused
    # with the estimate before anything is allocated or written (it was killed by
    # the kernel at 23 GB).
    from tendax.cli._main import main

    t0 = time.monotonic()
    code = main(["string", "grid", "--freqs", "0.25:4:0.001", "--E", "5e6:50e6:1e4",
                 "--eta", "1e8:4e8:1e8", "--chunk", "4", "--max-chunks", "1",
                 "--out", str(tmp_path / "big.zarr"), "--no-progress"])
    assert code == 2 and time.monotonic() - t0 < 60
    assert not (tmp_path / "big.zarr").exists()


def test_estimate_scales_with_members():
    small = grid._store.estimate(MODEL, 10_000, 100)
    big = grid._store.estimate(MODEL, 100_000, 100)
    per = sum(o.nbytes for o in MODEL.outputs) + 9
    assert small["store_bytes"] >= 10_000 * per and big["files"] > 9 * small["files"]
    assert big["driver_bytes"] - small["driver_bytes"] == 32 * 90_000


def test_two_drivers_started_at_once_on_a_new_path(tmp_path, monkeypatch, reference):
    # Both see no store and build one; the second rename once died with a raw
    # "OSError: [Errno 39] Directory not empty". Now the loser joins as a resume and
    # runs the chunks from the other end, each driver skipping chunks marked done, so
    # that the two share the 100 chunks (they met in the middle: at most a chunk or two
    # run twice) instead of both running all of them.
    from tendax.grid import _run

    out = tmp_path / "race.zarr"
    barrier = threading.Barrier(2, timeout=60)
    real, real_chunk = _run._store.create_on_disk, _run.run_chunk
    computed = []

    def racing_create(*args, **kwargs):
        barrier.wait()  # both drivers are past the existence check
        return real(*args, **kwargs)

    def counting_chunk(*args, **kwargs):
        info = real_chunk(*args, **kwargs)
        if not info["skipped"]:
            computed.append(info["chunk"])
        return info

    monkeypatch.setattr(_run._store, "create_on_disk", racing_create)
    monkeypatch.setattr(_run, "run_chunk", counting_chunk)
    results, errors = [], []

    def driver():
        try:
            results.append(grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=out,
                                         progress=False))
        except Exception:  # noqa: BLE001 - reported below
            import traceback

            errors.append(traceback.format_exc())

    threads = [threading.Thread(target=driver) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for res in results:
        _same(res, reference)
    _no_leftovers(out)
    assert not list(tmp_path.glob(".race.zarr.creating-*"))
    assert set(computed) == set(range(100)) and len(computed) <= 104, len(computed)


@pytest.mark.parametrize("chunk", [1, CHUNK, 64])
def test_store_estimate_bounds_the_store_on_disk(tmp_path, chunk):
    # It once counted the numbers only: 70 KB estimated, 1.58 MB on disk for small
    # chunks (each file takes a disk block), so the disk check passed and the disk then
    # filled mid-run. Now an upper bound within a small factor of what du reports.
    out = tmp_path / "size.zarr"
    grid.run_grid(MODEL, AXES, chunk_size=chunk, out=out, progress=False)
    on_disk = sum(f.stat().st_blocks * 512 for f in out.rglob("*")) + out.stat().st_blocks * 512
    est = grid._store.estimate(MODEL, 200, chunk)["store_bytes"]
    assert on_disk <= est <= 2.5 * on_disk, (chunk, on_disk, est)


def _du(path):
    path = pathlib.Path(path)
    return sum(f.stat().st_blocks * 512 for f in path.rglob("*")) + path.stat().st_blocks * 512


def noise_member(p, args, **settings):
    """The linear tendon law's outputs replaced by numbers zstd cannot compress."""
    out = tendon_member(p, args, **settings)
    noise = jnp.sin(p.E_hat * 7.3e-3 + jnp.arange(3.0))  # E_hat steps of 1e5: 730 rad
    return {**out, "stiffness": noise, "stress": noise[::-1]}


NOISE_MODEL = GridModel("tendon-noise", MODEL.params, noise_member, MODEL.outputs,
                        MODEL.settings)


def test_store_estimate_counts_the_definition_and_incompressible_chunks(tmp_path):
    # The group's zarr.json holds every axis value (one a line, ~30 bytes each) and
    # numbers that do not compress grow a little in zstd: 4,000 values of one axis in 2
    # chunks of such numbers made 434 KB on disk against an estimate of 401 KB that
    # counted the metadata as one 4 KiB block and a chunk as its raw bytes + 64.
    axes = {"E_hat": np.linspace(0.8e9, 1.2e9, 4000), "V_f": [0.5], "E_m": [1e6]}
    out = tmp_path / "long.zarr"
    res = grid.run_grid(NOISE_MODEL, axes, chunk_size=2000, out=out, progress=False)
    est = grid._store.estimate(NOISE_MODEL, 4000, 2000, res.meta)["store_bytes"]
    on_disk = _du(out)
    assert on_disk <= est <= 3 * on_disk + 64 * 1024, (on_disk, est)
    # zstd's worst case: random bytes grow by 9 bytes + 3 per 128 KiB block (measured),
    # within the bound at any size; 3 MiB + 4 KiB - 64 bytes is a size whose file
    # crosses the 4 KiB block that its raw bytes + 64 fit in.
    import zarr

    rng = np.random.default_rng(0)
    for nbytes in (3 << 20, (3 << 20) + 4096 - 64):
        a = zarr.create_array(store=str(tmp_path / f"r{nbytes}"), shape=(nbytes,),
                              chunks=(nbytes,), dtype="uint8")
        a[:] = rng.integers(0, 256, nbytes, dtype=np.uint8)
        f = (tmp_path / f"r{nbytes}" / "c" / "0").stat()
        bound = grid._store._chunk_file_bytes(nbytes)
        assert nbytes < f.st_size <= bound, (nbytes, f.st_size, bound)
        assert f.st_blocks * 512 <= grid._store._blocks(bound)


# -- read-only and full disks (tmpfs mounts; root in CI) --------------------------


def _mount_tmpfs(path, options):
    path.mkdir()
    try:
        subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                       check=True, capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as err:
        pytest.skip(f"cannot mount a tmpfs here ({err}); needs root")
    return path


def _umount(path):
    subprocess.run(["umount", "-l", str(path)], check=False, capture_output=True)


def test_read_only_directory_is_refused_before_any_chunk(tmp_path):
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
    else:  # root writes through permission bits: a read-only mount
        ro = _mount_tmpfs(tmp_path / "ro", "ro,size=1m")
    try:
        with pytest.raises(ValueError, match="cannot write in .*nothing was computed"):
            grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=ro / "g.zarr", progress=False)
    finally:
        if os.geteuid() == 0:
            _umount(ro)


def test_full_disk_is_refused_with_the_estimate_and_data_kept(reference, tmp_path):
    disk = _mount_tmpfs(tmp_path / "disk", "size=1m")  # the 40-member store fits
    try:
        small = disk / "small.zarr"
        axes = {"E_hat": AXES["E_hat"], "V_f": AXES["V_f"]}  # 40 members, fits
        grid.run_grid(MODEL, axes, chunk_size=CHUNK, out=small, progress=False,
                      max_chunks=2)
        before = _snapshot(small)
        # A grid whose estimate exceeds the free space: refused, nothing created.
        big = {"E_hat": np.linspace(0.8e9, 1.2e9, 20_000), **{"V_f": AXES["V_f"]}}
        with pytest.raises(ValueError, match="needs up to .* free on its disk"):
            grid.run_grid(MODEL, big, chunk_size=500, out=disk / "big.zarr", progress=False)
        assert not (disk / "big.zarr").exists()
        # Fill the disk, then resume: refused up front (the rest does not fit) ...
        with open(disk / "filler", "wb", buffering=0) as fh, pytest.raises(OSError):
            while True:  # unbuffered: the write itself meets ENOSPC
                fh.write(b"\0" * 4096)
        with pytest.raises(ValueError, match="free on its disk|no space left"):
            grid.run_grid(MODEL, axes, chunk_size=CHUNK, out=small, progress=False)
        # ... and a chunk written anyway meets ENOSPC as a clear error.
        with pytest.raises(ValueError, match="no space left .* rerun"):
            for k in range(2, 20):
                grid.run_chunk(str(small), MODEL, grid.GridResult.load(small).axes, CHUNK,
                               k)
        res = grid.GridResult.load(small)  # the store stays readable
        assert res.done.sum() >= 4
        _no_leftovers(small)
        (disk / "filler").unlink()
        done = grid.run_grid(MODEL, axes, chunk_size=CHUNK, out=small, progress=False)
        ref = grid.run_grid(MODEL, axes, chunk_size=CHUNK, progress=False)
        _same(done, ref)
        assert all(k in _snapshot(small) for k in before)  # nothing written was lost
    finally:
        _umount(disk)


# -- dask: one LocalCluster of two single-threaded worker processes ----------------

SPIN = 300_000


def spin_member(p, args, *, strains, tendon_model, rtol, atol, max_steps, spin):
    """The linear tendon law plus `spin` dependent iterations (a chunk that lasts)."""
    out = tendon_member(p, args, strains=strains, tendon_model=tendon_model, rtol=rtol, atol=atol,
                        max_steps=max_steps)
    x = jax.lax.fori_loop(0, spin, lambda i, x: jnp.sin(x) + 1e-3, p.V_f)
    return {**out, "work": x}


SPIN_MODEL = GridModel("tendon-spin", MODEL.params, spin_member,
                       MODEL.outputs + (Output("work"),), {**MODEL.settings, "spin": SPIN})


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    cloudpickle.register_pickle_by_value(__import__(__name__))  # spin_member to workers
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def spin_reference():
    return grid.run_grid(SPIN_MODEL, AXES, chunk_size=8, progress=False)


def test_dask_workers_write_the_same_store(client, spin_reference, tmp_path, capsys):
    out = tmp_path / "dask.zarr"
    res = grid.run_grid(SPIN_MODEL, AXES, chunk_size=8, out=out, executor=client)
    _same(res, spin_reference)  # bit for bit: the same compiled solve on each worker
    assert "member/s" in capsys.readouterr().err  # progress with rate and ETA
    _no_leftovers(out)


def test_dask_driver_holds_a_bounded_window_of_futures(client, tmp_path, monkeypatch):
    # The driver once submitted every chunk at once and polled them all with
    # distributed.wait: its memory grew with chunks x time. Now at most
    # IN_FLIGHT_PER_THREAD chunks per worker thread are in flight and each finished
    # future is released: 100 chunks of 2 members on 2 threads, never more than 4 chunk
    # futures held (the client's reference counts; +1: a release reaches them through
    # the client's event loop), none after the run, and no call of distributed.wait.
    import distributed

    from tendax.grid import _run

    def held():
        return sum(str(k).startswith("tendax-grid-chunk-") for k in list(client.refcount))

    submitted, peak, waits = [0], [0], [0]
    real_submit, real_wait = client.submit, distributed.wait

    def counting_submit(*args, **kwargs):
        future = real_submit(*args, **kwargs)  # not kept: the count is the driver's
        submitted[0] += 1
        peak[0] = max(peak[0], held())
        return future

    def counting_wait(*args, **kwargs):
        waits[0] += 1
        return real_wait(*args, **kwargs)

    monkeypatch.setattr(client, "submit", counting_submit)
    monkeypatch.setattr(distributed, "wait", counting_wait)
    res = grid.run_grid(MODEL, AXES, chunk_size=CHUNK, out=tmp_path / "window.zarr",
                        executor=client, progress=False)
    window = _run.IN_FLIGHT_PER_THREAD * sum(client.nthreads().values())
    assert submitted[0] == 100 and 2 <= peak[0] <= window + 1, (submitted, peak, window)
    assert waits[0] == 0
    t0 = time.monotonic()
    while held() and time.monotonic() - t0 < 5:
        time.sleep(0.01)
    assert held() == 0
    _same(res, grid.run_grid(MODEL, AXES, chunk_size=CHUNK, progress=False))


def test_sigkill_of_a_worker_mid_run_completes_equal(client, spin_reference, tmp_path):
    out = tmp_path / "worker-kill.zarr"
    pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]
    killed = {}

    def kill_when_half_started():
        done = out / "done" / "c"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:
            if done.exists() and len(list(done.iterdir())) >= 3:
                break
            time.sleep(0.005)
        killed["at"] = len(list(done.iterdir())) if done.exists() else 0
        os.kill(victim, signal.SIGKILL)

    killer = threading.Thread(target=kill_when_half_started)
    killer.start()
    res = grid.run_grid(SPIN_MODEL, AXES, chunk_size=8, out=out, executor=client,
                        progress=False)
    killer.join()
    assert killed["at"] < 25, "the grid ended before the kill: lengthen the chunks"
    _same(res, spin_reference)  # the dead worker's chunk ran again elsewhere
    _no_leftovers(out)


def test_definition_is_json_and_checked(store):
    meta = json.loads((store / "zarr.json").read_text())["attributes"]["tendax_grid"]
    assert meta["model"] == "tendon" and meta["chunk_size"] == CHUNK
    assert meta["units"]["E_hat"] == "Pa" and meta["settings"]["tendon_model"] == "linear"
    shutil.rmtree(store / "order")  # a store missing an array
    with pytest.raises(ValueError, match="not a readable tendax grid store"):
        grid.GridResult.load(store)


def test_linear_tendon_is_the_tendon_packages_law():
    """The grid's linear member is `tendax.tendon.linear_modulus` (one linear law), and
    the old keyword `law=` is refused naming `tendon_model`."""
    from tendax.tendon import linear_modulus, linear_stiffness

    p = MODEL.params
    out = MODEL.member(p, None, **dict(MODEL.settings))
    np.testing.assert_allclose(out["stiffness"][1:], linear_stiffness(p), rtol=1e-15)
    np.testing.assert_allclose(out["stress"][1:], linear_modulus(p) * np.array([0.02, 0.05]),
                               rtol=1e-15)
    with pytest.raises(TypeError, match="'law' is now 'tendon_model'"):
        grid.tendon_model(law="linear")


def test_tendon_grid_cli_runs_and_resumes(tmp_path, capsys):
    from tendax.cli._main import main

    out = tmp_path / "cli.zarr"
    argv = ["tendon", "grid", "--axis", "E_hat=0.8e9,1.2e9", "--axis", "V_f=0.3:0.7:0.2",
            "--strains=-0.01,0.02,0.05", "--tendon-model", "linear", "--chunk", "2",
            "--out", str(out), "--no-progress"]
    assert main(argv + ["--max-chunks", "1"]) == 0
    assert "2/6 done" in capsys.readouterr().out
    assert main(argv) == 0  # resumes
    assert "grid 2x3 (E_hat, V_f): 6/6 done, 0 failed" in capsys.readouterr().out
    ds = grid.open(out)
    p = MODEL.params
    k = p.A_t / p.x_o * (ds.V_f * ds.E_hat + (1 - ds.V_f) * p.E_m)
    got = ds.stiffness.sel(strain=0.02)
    np.testing.assert_allclose(got.values, k.transpose(*got.dims).values, rtol=1e-14)
