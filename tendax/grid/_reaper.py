"""Worker processes that exit with their driver, even one SIGKILLed while they start.

A dask worker process exits as soon as its parent dies (distributed's parent-alive
pipe), but only once its interpreter has imported distributed and reached that
watch: a driver SIGKILLed during cluster start-up left its workers running for that
import, 3-8 s on a loaded 2-core machine. A reaper closes the gap: a small process
(stdlib and psutil only, so it is watching in a fraction of the workers' start-up)
that records the driver's multiprocessing descendants every `PERIOD` s (`SLOW` s
after the first minute) and, when
the driver dies, terminates them (SIGTERM, then SIGKILL). Killing a worker at any
moment is safe for a grid store (every chunk file is written by a rename; `done`
after the outputs). The driver disarms it when its cluster closes (`disarm`).

This module imports nothing from tendax so that a test can load it alone.
"""

from __future__ import annotations

import subprocess
import sys

#: Seconds between the reaper's scans of the driver's descendants and checks of its life
#: during the first `STARTUP` s (a cluster's start), then `SLOW` (a scan reads all of
#: /proc: every 0.05 s it cost 9 % of a core on a machine of 100 processes).
PERIOD, STARTUP, SLOW = 0.05, 60.0, 1.0

_CODE = r"""
import os, select, sys, time, psutil
driver, period, startup, slow = psutil.Process(int(sys.argv[1])), *map(float, sys.argv[2:5])
seen, me, t0 = {}, os.getpid(), time.monotonic()

def is_worker(p):
    try:
        return p.pid != me and "multiprocessing" in " ".join(p.cmdline())
    except psutil.Error:
        return False

while True:
    try:
        if not driver.is_running() or driver.status() == psutil.STATUS_ZOMBIE:
            break
        for p in driver.children(recursive=True):
            if p.pid not in seen and is_worker(p):
                seen[p.pid] = p
    except psutil.NoSuchProcess:
        break
    fast = time.monotonic() - t0 < startup
    ready, _, _ = select.select([0], [], [], period if fast else slow)
    if ready:
        if os.read(0, 1):  # the driver disarmed the reaper: its cluster closed
            sys.exit(0)
        break  # the pipe closed without a word: the driver died
def running(p):  # an orphan's zombie (until init reaps it) counts as gone
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False

for signal in ("terminate", "kill"):
    alive = [p for p in seen.values() if running(p)]
    for p in alive:
        try:
            getattr(p, signal)()  # psutil checks the pid was not reused
        except psutil.Error:
            pass
    for _ in range(50):  # up to 1 s for SIGTERM to end them, then SIGKILL
        if not any(running(p) for p in alive):
            sys.exit(0)
        select.select([], [], [], 0.02)
"""


def start_reaper(driver_pid: int | None = None, period: float = PERIOD,
                 startup: float = STARTUP, slow: float = SLOW) -> subprocess.Popen:
    """Start a reaper of `driver_pid`'s (default: this process's) worker processes.

    **Arguments:**

    - `driver_pid`: the process whose multiprocessing descendants die with it.
    - `period`: seconds between scans for the first `startup` seconds, then `slow`.

    **Returns:** the reaper's `Popen`; pass it to `disarm` once the workers are closed.
    """
    import os

    pid = os.getpid() if driver_pid is None else int(driver_pid)
    # -I: isolated (no user site, no PYTHON* variables), -S: no site import, so that it
    # starts in tens of ms; psutil is found through the interpreter's own sys.path.
    import psutil

    site = os.path.dirname(os.path.dirname(psutil.__file__))
    code = f"import sys; sys.path.insert(0, {site!r})\n" + _CODE
    args = [str(pid), str(period), str(startup), str(slow)]
    return subprocess.Popen([sys.executable, "-I", "-S", "-c", code, *args],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def disarm(proc: subprocess.Popen) -> None:
    """Tell the reaper its driver closed the workers itself: it exits, killing nothing."""
    try:
        proc.stdin.write(b"q")
        proc.stdin.close()
    except (OSError, ValueError):  # already gone or disarmed
        pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
