"""Whole runs: Navigator on the fused kernel against Navigator on the numpy reference.

Same modes and events on every frame, v and omega to 1e-9, every percept of the record
to the kernel's stated tolerances (floats 1e-9, the time to contact 1e-4 in rate).
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from lowres_nav import Navigator, NavigatorConfig

from ..conftest import SHARED_DATA
from .frames import BUNDLED, REAL, bundled, sequence_frames

pytest.importorskip("numba", reason="numba is not installed (the [fast] extra): "
                                    "the fused kernel cannot be tested")

EXACT = ("index", "mode", "event", "light_pixels", "homing_shift", "end_of_corridor",
         "sad_minus", "sad_zero", "sad_plus", "texture")
TTC = ("ttc", "ttc_median", "ttc_corridor")


def _same(a: float | None, b: float | None, rel: float) -> bool:
    if a is None or b is None:
        return a is b
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rel * max(1.0, abs(a))


def _rate(x: float) -> float:
    return 0.0 if x == 0.0 or math.isinf(x) else (math.nan if math.isnan(x) else 1.0 / x)


def compare_runs(frames, config: NavigatorConfig | None = None, repeat: int = 1) -> int:
    """Step both navigators over ``frames`` (``repeat`` times); return frames compared."""
    ref, fast = Navigator(config, kernel="numpy"), Navigator(config, kernel="numba")
    assert (ref.kernel, fast.kernel) == ("numpy", "numba")
    k = 0
    for _ in range(repeat):
        for frame in frames:
            a, b = ref.step(frame, k / 30.0), fast.step(frame, k / 30.0)
            for name in EXACT:
                assert getattr(a, name) == getattr(b, name), (k, name)
            assert abs(a.v - b.v) <= 1e-9 and abs(a.omega - b.omega) <= 1e-9, k
            assert _same(a.light_col, b.light_col, 1e-9), k
            for name in ("entropy", "jeffrey", "grad_entropy_left", "grad_jeffrey_left",
                         "saliency_left", "grad_entropy_right", "grad_jeffrey_right",
                         "saliency_right", "turn_rad"):
                assert _same(getattr(a, name), getattr(b, name), 1e-9), (k, name)
            for name in TTC:
                ra, rb = _rate(getattr(a, name)), _rate(getattr(b, name))
                assert _same(rb, ra, 1e-4) or abs(ra - rb) <= 1e-4 * abs(ra), (k, name)
            k += 1
    assert np.array_equal(ref.last_image, fast.last_image)
    return k


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_sequences(name):
    frames = sequence_frames(bundled(name))
    modes = set()
    ref = Navigator(kernel="numpy")
    for i, f in enumerate(frames):
        modes.add(ref.step(f, i / 30.0).mode)
    assert len(modes) >= 2  # the run goes through the mode logic, not one mode throughout
    assert compare_runs(frames, repeat=2) == 2 * len(frames)


@pytest.mark.parametrize("config", [
    NavigatorConfig(ttc_method="axis", light_detector="threshold", end_rule="absolute"),
    NavigatorConfig(light_apex="centre", ttc_baseline_frames=1, camera_hfov_deg=116.0),
], ids=["2008-rules", "wide-lens"])
def test_bundled_sequence_other_configs(config):
    assert compare_runs(sequence_frames(bundled("sim_l_turn")), config) > 0


def test_bgr_frames_through_the_fused_conversion():
    frames = [np.repeat(f[:, :, None], 3, axis=2) if f.ndim == 2 else f
              for f in sequence_frames(bundled("sim_straight_end"))]
    rng = np.random.default_rng(5)  # a colour cast, so the channels differ
    frames = [np.clip(f * rng.uniform(0.6, 1.2, 3), 0, 255).astype(np.uint8) for f in frames]
    compare_runs(frames)


@pytest.mark.parametrize("name", REAL)
def test_real_sequences(name):
    folder = SHARED_DATA / name
    if not folder.is_dir():
        pytest.skip(f"shared data folder {folder} is absent (only CI and developers have it)")
    compare_runs(sequence_frames(folder))


def test_short_closed_loop_sim_run(tmp_path):
    """The simulator closes the loop: any difference in a command would move the robot
    and change every later frame."""
    from lowres_nav.sim.runner import run_sim

    rows = {}
    for kernel in ("numpy", "numba"):
        out = tmp_path / kernel
        run_sim("facing-wall", out, seed=1, seconds=8.0, plot=False, mapping=False,
                config=NavigatorConfig(kernel=kernel))
        with open(out / "frames.csv", newline="") as fh:
            rows[kernel] = list(csv.DictReader(fh))
    assert len(rows["numpy"]) == len(rows["numba"]) >= 200
    modes = set()
    for a, b in zip(rows["numpy"], rows["numba"]):
        assert (a["mode"], a["event"]) == (b["mode"], b["event"])
        assert abs(float(a["v"]) - float(b["v"])) <= 1e-9
        assert abs(float(a["omega"]) - float(b["omega"])) <= 1e-9
        modes.add(a["mode"])
    assert {"wall_stop", "turning", "centering"} <= modes  # stop, turn and drive


def test_reset_and_home_behave_the_same():
    frames = sequence_frames(bundled("sim_l_turn"))
    ref, fast = Navigator(kernel="numpy"), Navigator(kernel="numba")
    for nav in (ref, fast):
        for i, f in enumerate(frames[:40]):
            nav.step(f, i / 30.0)
        nav.reset()
        nav.set_home(nav.last_image if nav.last_image is not None else np.zeros((24, 32),
                                                                                np.uint8))
    for i, f in enumerate(frames[40:80]):
        a, b = ref.step(f, i / 30.0), fast.step(f, i / 30.0)
        assert (a.mode, a.homing_shift, a.sad_zero, a.ttc == b.ttc or
                abs(_rate(a.ttc) - _rate(b.ttc)) <= 1e-4 * abs(_rate(a.ttc))) == \
            (b.mode, b.homing_shift, b.sad_zero, True)
        assert _same(a.jeffrey, b.jeffrey, 1e-9)


def test_warm_up_and_stages():
    nav = Navigator(kernel="numba")
    spent = nav.warm_up()
    assert set(spent) == {"import_s", "compile_or_load_s"} and spent["compile_or_load_s"] >= 0
    nav.stage_marks = []
    nav.step(np.zeros((240, 320, 3), np.uint8), 0.0)
    assert len(nav.stage_marks) == len(nav.stages) + 1
    assert nav.stages[1] == "percepts (fused kernel)"
