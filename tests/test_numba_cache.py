"""The numba cache is invalidated when any source of the compiled kernels changes."""

import os

import pytest

from models import _numba_cache as nc


def _tree(tmp_path):
    for name in nc.SOURCES:
        (tmp_path / name).write_text(f"# {name}\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    kernels = [cache / "multibody.integrate-700.py311.nbi", cache / "multibody.integrate-700.py311.1.nbc",
               cache / "quarter_car._integrate-36.py311.nbi"]
    for k in kernels:
        k.write_bytes(b"x")
    other = cache / "pavement.cpython-311.pyc"
    other.write_bytes(b"x")
    return cache, kernels, other


def test_first_use_removes_unstamped_kernels_then_keeps_them(tmp_path):
    cache, kernels, other = _tree(tmp_path)
    assert nc.invalidate_if_stale(tmp_path) is True
    assert not any(k.exists() for k in kernels) and other.exists()
    assert (cache / nc.STAMP).read_text().strip() == nc.sources_hash(tmp_path)
    for k in kernels:  # numba writes them again
        k.write_bytes(b"x")
    assert nc.invalidate_if_stale(tmp_path) is False
    assert all(k.exists() for k in kernels)


def test_change_in_a_called_module_invalidates_the_callers_kernels(tmp_path):
    cache, kernels, other = _tree(tmp_path)
    nc.invalidate_if_stale(tmp_path)
    for k in kernels:
        k.write_bytes(b"x")
    (tmp_path / "control.py").write_text("# a changed control law\n")  # not the kernels' file
    assert nc.invalidate_if_stale(tmp_path) is True
    assert not any(k.exists() for k in kernels) and other.exists()
    assert list(cache.glob("*.tmp")) == []


@pytest.mark.skipif(bool(os.environ.get("NUMBA_CACHE_DIR")), reason="caller owns the cache")
def test_package_cache_is_stamped_with_the_current_sources():
    from pathlib import Path

    import models
    pkg = Path(models.__file__).parent
    stamp = pkg / "__pycache__" / nc.STAMP
    assert stamp.read_text().strip() == nc.sources_hash(pkg)
