"""The navigator's modes (:mod:`lowres_nav.navigator` documents them and re-exports these)."""

CENTERING = "centering"
HOMING = "homing"
TURNING = "turning"
END_OF_CORRIDOR = "end_of_corridor"
WALL_STOP = "wall_stop"
MODES = (CENTERING, HOMING, TURNING, END_OF_CORRIDOR, WALL_STOP)
