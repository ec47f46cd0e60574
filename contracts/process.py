"""Process-wide settings and calls the stages share: the C heap given back, numba's messages.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os


def release_free_heap():
    """glibc's malloc_trim(0): free heap pages back to the system (a no-op elsewhere). A large
    factor or mesh freed stays resident as free heap otherwise, and later large arrays are new
    mappings beside it."""
    try:
        ctypes.CDLL(ctypes.util.find_library("c")).malloc_trim(0)
    except (OSError, AttributeError, TypeError):
        pass


def quiet_numba():
    """Before numba is imported: its error messages uncoloured. It colours them through
    colorama, whose reset at exit writes an escape code to stdout when that is a terminal, as
    under mpirun: it followed a command's JSON output."""
    os.environ.setdefault("NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING", "1")
