"""The disk store of built coverings (IO kept out of ``isocert.safety.covering``)."""

from __future__ import annotations

from isocert.safety.covering import CoveringCache


def cached_coverings(n: int) -> CoveringCache:
    """A covering cache of ``n`` ellipses per covering, backed by the default disk store."""
    return CoveringCache(n)
