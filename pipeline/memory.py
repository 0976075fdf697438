"""Handing freed memory back to the operating system.

CPython and numpy allocate through the C library's ``malloc``. glibc keeps what is freed in its
heaps for reuse: a page is returned to the system only when it lies at the top of a heap (and
more than ``M_TRIM_THRESHOLD`` is free there), or when the allocation was large enough to be
mapped on its own, and glibc raises that size (``M_MMAP_THRESHOLD``) every time such a block is
freed. A process that once held a route's path loads (0.7 GB on an 18 km route) can therefore
keep many of those pages after the loads are freed, and a worker process the memory of the
largest task it ran while it waits idle for the next (measured: the flow's process stayed at
1.2-1.4 GB on an 18 km route with 54 runs after its vehicle runs' frames were freed). ``malloc_trim(0)`` returns every free
whole page of every heap (glibc >= 2.8); Dask's workers trim for the same reason.

:func:`trim` is called where a stage has just freed much: the damage stage after it releases
path loads, the flow after gathering the simulations, after assembling and after writing, and
each worker process after each task (a task hook of the flow). It only returns
pages that are free: results are unchanged. Elsewhere than glibc (musl, macOS) it only
collects garbage.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import gc


@functools.cache
def _malloc_trim():
    """glibc's ``malloc_trim`` or None where the C library has none."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        fn = libc.malloc_trim
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_size_t]
    fn.restype = ctypes.c_int
    return fn


def trim() -> bool:
    """Collect garbage, then return the free pages of this process's heaps to the system.

    Returns
    -------
    bool
        True when glibc's ``malloc_trim`` ran (and released some memory or not), False where
        the C library has none (only the garbage collection ran).
    """
    gc.collect()
    fn = _malloc_trim()
    if fn is None:
        return False
    fn(0)
    return True
