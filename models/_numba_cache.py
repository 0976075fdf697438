"""Keep numba's on-disk cache of the compiled kernels consistent with all of their sources.

numba's cache (``cache=True``) checks only the time stamp and size of the file that defines a
compiled function. The kernels of ``models.quarter_car``, ``models.multibody`` and ``models.batch`` inline
``models.control.damping_law``: after a change to ``control.py`` alone numba would keep loading
kernels compiled with the old control laws. :func:`invalidate_if_stale` closes that gap: it
hashes every source file of the package that holds compiled code and, when the hash differs
from the one recorded beside the cache, removes the cached kernels (numba then recompiles them
once) and records the new hash.

Only the default cache location (``models/__pycache__``) is managed; with ``NUMBA_CACHE_DIR``
set the caller owns the cache.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: files whose compiled functions call one another; a change in any of them invalidates all
SOURCES = ("control.py", "quarter_car.py", "multibody.py", "batch.py", "_lanes.py")
STAMP = "numba-sources.sha256"


def sources_hash(package_dir: Path, sources=SOURCES) -> str:
    """SHA-256 over the named source files of ``package_dir`` (name and bytes of each)."""
    h = hashlib.sha256()
    for name in sources:
        p = Path(package_dir) / name
        h.update(name.encode())
        h.update(p.read_bytes() if p.exists() else b"")
    return h.hexdigest()


def invalidate_if_stale(package_dir: Path, cache_dir: Path | None = None,
                        sources=SOURCES) -> bool:
    """Remove cached numba kernels of ``package_dir`` if its sources changed since they were made.

    Parameters
    ----------
    package_dir : Path
        Folder of the source files.
    cache_dir : Path, optional
        numba's cache folder for them; default ``package_dir / "__pycache__"``.
    sources : sequence of str
        File names whose change invalidates every cached kernel.

    Returns
    -------
    bool
        True if cached kernels were removed.

    Notes
    -----
    Best effort and never fatal: on a read-only installation nothing is removed (numba itself
    then cannot write a cache either). The stamp is written atomically after the removal, so a
    process interrupted in between removes again next time.
    """
    package_dir = Path(package_dir)
    cache_dir = Path(cache_dir) if cache_dir is not None else package_dir / "__pycache__"
    stamp = cache_dir / STAMP
    digest = sources_hash(package_dir, sources)
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    removed = False
    try:
        cache_dir.mkdir(exist_ok=True)
        stems = tuple(Path(s).stem + "." for s in sources)
        for f in cache_dir.iterdir():
            if f.suffix in (".nbi", ".nbc") and f.name.startswith(stems):
                try:
                    f.unlink()
                    removed = True
                except FileNotFoundError:  # another process removed it first
                    pass
        tmp = cache_dir / f"{STAMP}.{os.getpid()}.tmp"
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        return removed
    return removed


def ensure_fresh() -> None:
    """Apply :func:`invalidate_if_stale` to this package's default cache (no-op with
    ``NUMBA_CACHE_DIR`` set)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    invalidate_if_stale(Path(__file__).resolve().parent)
