"""The fused fast kernel: every per-frame percept of :class:`~lowres_nav.navigator.Navigator`
in two compiled calls (downsampling, then the percepts), with numba.

The readable numpy functions in :mod:`lowres_nav.metrics` stay the reference; this
package mirrors them (``tests/kernel`` checks it bit for bit where the reference's
arithmetic is exact, and to a stated tolerance where the reference sums in float32).
numba is optional (``pip install 'lowres-nav[fast]'``): the navigator's ``kernel`` key
(``"auto"``, ``"numba"``, ``"numpy"``) picks the path, ``"auto"`` the kernel when numba is
importable. Nothing here imports numba until a kernel is made.
"""

from __future__ import annotations

import importlib.util
import time

from ..errors import ConfigError

#: values of the navigator's ``kernel`` key
KERNELS = ("auto", "numba", "numpy")


def numba_available() -> bool:
    """True when numba can be imported (checked without importing it)."""
    return importlib.util.find_spec("numba") is not None


def resolve(choice: str) -> str:
    """The path a ``kernel`` setting selects: ``"numba"`` or ``"numpy"``.

    ``"numba"`` without numba installed raises :class:`ConfigError` saying how to get it.
    """
    if choice not in KERNELS:
        raise ConfigError(f"config key 'kernel' must be one of {', '.join(KERNELS)}, "
                          f"got {choice!r}")
    if choice == "numpy":
        return "numpy"
    if numba_available():
        return "numba"
    if choice == "numba":
        raise ConfigError("kernel 'numba' needs numba, which is not installed: "
                          "pip install 'lowres-nav[fast]' (or set kernel = 'auto' or 'numpy')")
    return "numpy"


def make_kernel(config):
    """A :class:`~lowres_nav.kernel.percepts.FusedPercepts` for this navigator config."""
    from .percepts import FusedPercepts

    return FusedPercepts(config)


def warm_up() -> dict[str, float]:
    """Compile (or load from the on-disk cache) every kernel a navigator may call, on
    synthetic frames (and the event framer's, on synthetic events), before a live loop's
    first camera frame. Returns seconds spent:
    ``{"import_s", "compile_or_load_s"}``. A no-op returning zeros without numba."""
    if not numba_available():
        return {"import_s": 0.0, "compile_or_load_s": 0.0}
    t0 = time.perf_counter()
    from . import percepts

    t1 = time.perf_counter()
    percepts.compile_all()
    _compile_events()
    t2 = time.perf_counter()
    return {"import_s": t1 - t0, "compile_or_load_s": t2 - t1}


def _compile_events() -> None:
    """The event framer's compiled entry points (lowres_nav.kernel._events_jit), on a few
    synthetic events of the types the readers and the simulator give."""
    import numpy as np

    from ..events.core import Events
    from ..events.frames import EventFramer, FrameSpec

    framer = EventFramer(FrameSpec(), (64, 48), kernel="numba")
    n = 8
    framer.push(Events(np.arange(n, dtype=np.int64), np.arange(n, dtype=np.uint16),
                       np.arange(n, dtype=np.uint16), np.arange(n) % 2 == 0))
    framer.frame(n + 1)


def warm_up_repeat() -> dict[str, float]:
    """As :func:`warm_up` for the repeat controller's compiled matcher."""
    if not numba_available():
        return {"import_s": 0.0, "compile_or_load_s": 0.0}
    t0 = time.perf_counter()
    from . import repeat

    t1 = time.perf_counter()
    repeat.compile_all()
    t2 = time.perf_counter()
    return {"import_s": t1 - t0, "compile_or_load_s": t2 - t1}
