"""Keep glibc's heap from holding on to memory freed during long runs.

glibc serves a request of M_MMAP_THRESHOLD bytes or more (128 KiB at start) with an mmap
of its own, which goes back to the system when it is freed. But whenever such a block is
freed, glibc raises the threshold to that block's size (up to 32 MiB): after the first
frames, the read-backs, noise volumes and llvmpipe's textures (each 0.1 to 16 MB) are cut
from the main heap instead, and when what is made and freed changes from frame to frame (a
new seed: a new noise texture and new per-vertex snow) the freed pieces are not reused in
place. The heap grew by 0.5 to 1 MB a frame, from 230 MB to 800 MB–1.2 GB in 1,200 frames
of 320x240, all of it free memory (``malloc_trim(0)`` gave it back). Setting the threshold
once (``mallopt``) turns the dynamic threshold off, so large blocks go back to the system
as they are freed; the frame time is the same.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

#: glibc's own starting M_MMAP_THRESHOLD, bytes: blocks this big or bigger are mmapped.
MMAP_THRESHOLD_BYTES = 128 * 1024
#: mallopt's parameter number for M_MMAP_THRESHOLD (malloc.h).
M_MMAP_THRESHOLD = -3
#: Environment variables through which a user sets glibc's malloc (left alone then).
GLIBC_MALLOC_ENV = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_",
                    "MALLOC_MMAP_MAX_")
#: Set to "system" to keep glibc's dynamic threshold.
OPT_OUT_ENV = "SNOWCOVER_MALLOC"

_state = {"done": False, "set": False}


def fix_mmap_threshold() -> bool:
    """Once per process: pin glibc's mmap threshold at MMAP_THRESHOLD_BYTES, unless the
    user chose malloc settings (GLIBC_MALLOC_ENV, ``GLIBC_TUNABLES`` with ``malloc``, or
    ``SNOWCOVER_MALLOC=system``) or the C library is not glibc. Whether it was set."""
    if _state["done"]:
        return _state["set"]
    _state["done"] = True
    if (os.environ.get(OPT_OUT_ENV) == "system" or any(v in os.environ for v in GLIBC_MALLOC_ENV)
            or "malloc" in os.environ.get("GLIBC_TUNABLES", "")):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt), or no libc found
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _state["set"] = bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES))
    return _state["set"]
