"""Ctrl-C as ffrf reports it: one line on stderr, exit code 130, no traceback, and no output of
the unfinished stage (every file is written atomically, so none is left half-written).

In Python code SIGINT raises KeyboardInterrupt, which the CLI turns into that line. Inside
gmsh it cannot: importing gmsh sets SIGINT to the default action (the process dies silently),
and a long meshing call runs no Python bytecode to raise in. `exit_on_interrupt` covers such
calls: a watcher thread learns of SIGINT through the signal wakeup fd, prints the line and exits
at once (ctypes releases the GIL during the foreign call).
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

MESSAGE = "ffrf: interrupted; no output was written by the unfinished stage"
EXIT_CODE = 130                            # 128 + SIGINT, what shells report for Ctrl-C


def launch_rank() -> int:
    """This process's rank under mpirun (0 when not launched by MPI), from the launcher's
    environment: known before MPI is initialised, and after it has failed."""
    return int(os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMI_RANK", 0)))


def launch_size() -> int:
    """The number of ranks mpirun started (1 when not launched by MPI), as launch_rank."""
    return int(os.environ.get("OMPI_COMM_WORLD_SIZE", os.environ.get("PMI_SIZE", 1)))


def report():
    if launch_rank() == 0:
        print(MESSAGE, file=sys.stderr, flush=True)


@contextlib.contextmanager
def exit_on_interrupt():
    """Within the block, Ctrl-C reports and exits the process with EXIT_CODE immediately.

    Python's C-level handler, in whichever thread the kernel delivers SIGINT to (gmsh's and
    BLAS's threads too), writes the signal number to the wakeup fd at once; a watcher thread
    reading it exits without waiting for the main thread to run Python again."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    r, w = os.pipe()
    os.set_blocking(w, False)
    previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    done = threading.Event()

    def watch():
        while not done.is_set():
            data = os.read(r, 64)
            if not done.is_set() and signal.SIGINT in data:
                report()
                os._exit(EXIT_CODE)

    watcher = threading.Thread(target=watch, name="ffrf-sigint", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        signal.set_wakeup_fd(previous)
        os.write(w, b"\0")                   # wake the watcher to end
        watcher.join()
        os.close(r)
        os.close(w)
