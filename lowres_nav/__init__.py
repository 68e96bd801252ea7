"""lowres-nav: a 32x24 grayscale vision navigator for indoor corridor robots."""

from . import metrics
from .config import NavigatorConfig, load_config
from .metrics import downsample
from .navigator import MODES, FrameRecord, Navigator

__version__ = "0.1.0"
__all__ = ["FrameRecord", "MODES", "Navigator", "NavigatorConfig", "downsample", "load_config",
           "metrics", "__version__"]
