"""Shared set-up of the event end-check tests: a navigator homing in a settled corridor."""

import numpy as np

from lowres_nav import Navigator
from lowres_nav.navigator import HOMING


def homing_navigator(cfg) -> tuple[Navigator, np.ndarray]:
    """A navigator (numpy kernel) homing 10 s into a corridor, its home view a flat grey
    24x32 image, and that image (the percepts the tests feed it are constructed)."""
    nav = Navigator(cfg.replace(kernel="numpy"))
    img = np.full((24, 32), 128, np.uint8)
    nav.mode = HOMING
    nav._started = True
    nav._corridor_s = 10.0  # settled in the corridor
    nav.set_home(img)
    return nav, img
