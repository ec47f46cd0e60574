"""gmsh's Python API, imported in one place: gmsh 4.8's import sets SIGINT to the default action
(Ctrl-C would kill the process without a word until gmsh.finalize), so Python's handler is put
back here; the meshing calls themselves run under contracts.interrupt.exit_on_interrupt."""
import signal

import gmsh

if signal.getsignal(signal.SIGINT) is signal.SIG_DFL:
    signal.signal(signal.SIGINT, signal.default_int_handler)

__all__ = ["gmsh"]
