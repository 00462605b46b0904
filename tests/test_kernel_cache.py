"""The compiled-kernel cache is emptied when, and only when, a kernel source changes."""

import os

from fluidroll_env.physics import kernel_cache as _kernel_cache


def _fake_package(tmp_path):
    for name in _kernel_cache.KERNEL_SOURCES:
        (tmp_path / name).write_text(f"# {name}\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    return cache


def test_cache_is_kept_while_sources_are_unchanged_and_emptied_when_one_changes(tmp_path):
    """A stale .nbi/.nbc set is removed after any kernel source changes, kept otherwise."""
    cache = _fake_package(tmp_path)
    (cache / "dynamics.f-1.py311.nbi").write_text("index")
    assert _kernel_cache.refresh(str(tmp_path)) is True  # no stamp yet: start clean
    assert not list(cache.glob("*.nb[ci]"))
    (cache / "integrate.g-2.py311.nbi").write_text("index")
    (cache / "integrate.g-2.py311.1.nbc").write_text("code")
    (cache / "other.cpython-311.pyc").write_text("bytecode")
    assert _kernel_cache.refresh(str(tmp_path)) is False
    assert len(list(cache.glob("*.nb[ci]"))) == 2
    (tmp_path / "dynamics.py").write_text("# dynamics.py, edited\n")
    assert _kernel_cache.refresh(str(tmp_path)) is True
    assert not list(cache.glob("*.nb[ci]"))
    assert (cache / "other.cpython-311.pyc").exists()  # only numba's files go


def test_the_installed_package_has_a_current_stamp():
    """Importing the package leaves a stamp that matches its kernel sources."""

    folder = os.path.dirname(_kernel_cache.__file__)
    with open(os.path.join(folder, "__pycache__", _kernel_cache.STAMP_NAME)) as f:
        assert f.read().strip() == _kernel_cache.sources_hash(folder)
