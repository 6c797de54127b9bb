"""pybullet, imported without the "pybullet build time" line it prints on stderr.

``from isocert.sim.pybullet_quiet import pb`` instead of ``import pybullet as pb``: the first
import happens here, with file descriptor 2 silenced (``isocert.sim.runtime.stderr_silenced``).
"""

from __future__ import annotations

from isocert.sim.runtime import stderr_silenced

with stderr_silenced():
    import pybullet as pb

__all__ = ["pb"]
