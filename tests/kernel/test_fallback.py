"""The kernel choice without numba: runs everywhere (CI, and a plain install without [fast])."""

from __future__ import annotations

import numpy as np
import pytest

import lowres_nav.kernel as kernel
from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.config import load_config
from lowres_nav.errors import ConfigError


@pytest.fixture
def no_numba(monkeypatch):
    monkeypatch.setattr(kernel, "numba_available", lambda: False)


def test_auto_without_numba_is_the_numpy_path(no_numba):
    nav = Navigator()
    assert nav.kernel == "numpy" and nav.stages[1] == "histogram and entropy"
    assert nav.warm_up() == {"import_s": 0.0, "compile_or_load_s": 0.0}
    rec = nav.step(np.full((240, 320, 3), 90, np.uint8), 0.0)
    assert rec.mode in ("wall_stop", "centering")


def test_numba_without_numba_is_a_clear_error(no_numba):
    with pytest.raises(ConfigError, match=r"needs numba.*lowres-nav\[fast\]"):
        Navigator(NavigatorConfig(kernel="numba"))
    with pytest.raises(ConfigError, match="needs numba"):
        Navigator(kernel="numba")


def test_numpy_is_always_honoured():
    assert Navigator(kernel="numpy").kernel == "numpy"
    assert Navigator(NavigatorConfig(kernel="numpy")).kernel == "numpy"


def test_auto_picks_numba_when_installed():
    want = "numba" if kernel.numba_available() else "numpy"
    assert Navigator().kernel == want


def test_bad_kernel_values(tmp_path):
    with pytest.raises(ConfigError, match="kernel"):
        NavigatorConfig(kernel="cuda")
    with pytest.raises(ConfigError, match="kernel"):
        Navigator(kernel="fast")
    path = tmp_path / "nav.toml"
    path.write_text('[navigator]\nkernel = "numpy"\n')
    assert load_config(path).kernel == "numpy"


def test_cache_dir_when_the_install_is_read_only(monkeypatch, tmp_path):
    pytest.importorskip("numba", reason="numba is not installed (the [fast] extra)")
    from lowres_nav.kernel import _jit

    pkg, home = tmp_path / "pkg", tmp_path / "home"
    writable = set()
    monkeypatch.setattr(_jit.os, "access", lambda p, mode: p in writable)
    assert _jit.cache_dir(pkg, home, "/somewhere") is None  # NUMBA_CACHE_DIR wins
    assert _jit.cache_dir(pkg, home, None).startswith(_jit.tempfile.gettempdir())
    writable.add(home)  # numba's own user-wide cache
    assert _jit.cache_dir(pkg, home, None) is None
    writable = {pkg}
    assert _jit.cache_dir(pkg, home, None) is None
