"""gmsh's Python API, imported in one place. gmsh 4.8's gmsh.py sets SIGINT to the default action
at import (Ctrl-C would kill the process without a word: through the half second that loading
libgmsh takes, and then until gmsh.finalize), so its import runs with that one call declined and
Python's handler kept; the meshing calls themselves run under contracts.interrupt.exit_on_interrupt."""
import signal

_set_handler = signal.signal


def _keep_sigint(signum, handler):
    if signum == signal.SIGINT and handler is signal.SIG_DFL:
        return signal.getsignal(signal.SIGINT)
    return _set_handler(signum, handler)


signal.signal = _keep_sigint
try:
    import gmsh
finally:
    signal.signal = _set_handler

__all__ = ["gmsh"]
