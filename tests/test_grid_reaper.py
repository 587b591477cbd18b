"""Worker processes exit with their driver (`tendax.grid._reaper`), SIGKILLed or not.

A real driver process (an interpreter that loads `_reaper.py` alone: no jax, no dask,
so that it starts in well under a second) starts the reaper, then a multiprocessing
"worker" that would sleep for a minute and has no watch of its own (a dask worker's
only starts once it has imported distributed: 3-8 s after a driver killed during
cluster start-up). The driver is SIGKILLed.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

import psutil
import pytest

from tendax.grid import _reaper

DRIVER = textwrap.dedent("""
    import importlib.util, multiprocessing, sys, time
    spec = importlib.util.spec_from_file_location("_reaper", sys.argv[1])
    reaper = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(reaper)
    proc = reaper.start_reaper()
    time.sleep(0.3)  # the reaper's first scan (the workers of a cluster start later)
    worker = multiprocessing.get_context("spawn").Process(target=time.sleep, args=(60,))
    worker.start()
    time.sleep(0.3)  # a scan sees the worker
    if sys.argv[2] == "disarm":
        reaper.disarm(proc)
    print(worker.pid, proc.pid, flush=True)
    time.sleep(60)
""")


def _gone_within(pid, seconds):
    end = time.monotonic() + seconds
    while True:  # checked at least once
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        if time.monotonic() > end:
            return False
        time.sleep(0.01)


@pytest.mark.parametrize("mode", ["kill", "disarm"])
def test_workers_exit_with_a_sigkilled_driver_unless_disarmed(mode):
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, _reaper.__file__, mode],
                              stdout=subprocess.PIPE, text=True)
    worker, reaper = (int(x) for x in driver.stdout.readline().split())
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    try:
        if mode == "kill":
            # The reaper scans every 0.05 s and sends SIGTERM: 2 s is slack for load.
            assert _gone_within(worker, 2.0), "the worker outlived its driver by > 2 s"
            assert _gone_within(reaper, 2.0)
        else:  # disarmed (the cluster closed): the reaper has left, the worker is spared
            assert _gone_within(reaper, 0.0)
            assert not _gone_within(worker, 0.5)
    finally:
        try:
            psutil.Process(worker).kill()
        except psutil.NoSuchProcess:
            pass
