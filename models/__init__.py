"""trackwear: models."""

from models._numba_cache import ensure_fresh as _ensure_fresh

# numba's cache tracks only the file that defines a kernel; the kernels inline control.py
_ensure_fresh()
