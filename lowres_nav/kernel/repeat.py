"""The repeat controller's side of the kernel: :class:`RepeatMatcher` holds the route's
normalised keyframes in the layout the compiled matcher (:mod:`._repeat_jit`) reads, so
that a repeat step's matching is one compiled call after the fused downsampling.
"""

from __future__ import annotations

import numpy as np

from ..repeat.match import normalise
from . import _repeat_jit as R
from .percepts import downsample, warm_up_frames


class RepeatMatcher:
    """Matching of live frames against a route's keyframes (``images``: (N, H, W) uint8)."""

    def __init__(self, images, patch: int, max_shift: int) -> None:
        imgs = [np.ascontiguousarray(im, dtype=np.uint8) for im in images]
        h, w = imgs[0].shape
        self.patch, self.max_shift = int(patch), int(max_shift)
        # the keyframes normalised by the reference itself (once, at load)
        keys = np.stack([normalise(im, patch) for im in imgs])
        self.keys = np.empty((len(imgs), h * (w + 2 * self.max_shift)), np.float32)
        for key, padded in zip(keys, self.keys):
            R.pad_rows(key, self.max_shift, padded)
        self.key_col_energy = (keys.astype(np.float64) ** 2).sum(axis=1)  # (N, W)
        self.live = np.empty((h, w), np.float32)
        n_s = 2 * self.max_shift + 1
        self._scores = np.empty((len(imgs), n_s))
        self._profile = np.empty(len(imgs))

    downsample = staticmethod(downsample)
    along_search = staticmethod(R.along_search)

    def match(self, img: np.ndarray, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """(scores (hi - lo, n_shifts), profile (hi - lo,)) of the 24x32 uint8 ``img``
        against keyframes lo..hi-1, as match.shift_scores and its row maxima; the
        normalised live image is left in :attr:`live`. The arrays are reused by the next
        call."""
        if not (img.flags.c_contiguous and img.dtype == np.uint8):
            img = np.ascontiguousarray(img, dtype=np.uint8)
        scores, profile = self._scores[:hi - lo], self._profile[:hi - lo]
        R.match_frame(img, self.patch, self.keys, self.key_col_energy, lo, hi,
                      self.max_shift, self.live, scores, profile)
        return scores, profile


def compile_all() -> None:
    """Compile (or load) the matcher's entry points on a synthetic route, and the
    downsampling for every frame type a controller is given (gray and BGR, writable and
    read-only: each array type is compiled separately)."""
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (4, 24, 32), dtype=np.uint8)
    m = RepeatMatcher(images, 5, 8)
    for f in warm_up_frames():
        _, profile = m.match(m.downsample(f), 0, 4)
    m.along_search(profile, np.array([False, True, False, False]), np.arange(4.0), 0, 1.0,
                   0.1, 0.02)
