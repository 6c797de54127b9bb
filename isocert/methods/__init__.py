"""Methods a cell is run with: one module per method, one registry (``METHODS``).

Adding a method: a module with a class implementing :class:`isocert.methods.base.Method`, one
line in ``METHODS`` and its name in ``isocert.model.cell.MethodName``. The loop, ``simulate`` and
``compare`` know methods only through the protocol.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from isocert.methods.base import Method, MethodRun, NotApplicableError, Outcome, StepState
from isocert.methods.nominal import Nominal
from isocert.methods.pfl_conservative import PflSpeedCap, PflTimeScaled
from isocert.methods.ssm import Ssm
from isocert.methods.zcbf import Zcbf
from isocert.model.build import Cell

__all__ = [
    "BASELINES",
    "METHODS",
    "Method",
    "MethodRun",
    "NotApplicableError",
    "Outcome",
    "StepState",
    "make_method",
    "takes_gamma",
]


@dataclass(frozen=True)
class Entry:
    """A registered method: how to configure it for a cell, and whether it runs the ZCBF
    filter (then it runs once per gamma and decides the verdict)."""

    build: Callable[[Cell], Method]
    filtered: bool = False


#: name -> entry, in the order runs are listed.
METHODS: dict[str, Entry] = {
    "nominal": Entry(lambda cell: Nominal()),
    "pfl_conservative": Entry(PflSpeedCap.for_cell),
    "pfl_scaled": Entry(PflTimeScaled.for_cell),
    "ssm": Entry(lambda cell: Ssm.for_cell(cell, scaling=True)),
    "ssm_stop": Entry(lambda cell: Ssm.for_cell(cell, scaling=False)),
    "zcbf": Entry(lambda cell: Zcbf(), filtered=True),
}

#: Methods that serve as a comparison only (they do not decide the verdict).
BASELINES = tuple(name for name, entry in METHODS.items() if not entry.filtered)


def takes_gamma(name: str) -> bool:
    """True for the methods that run the ZCBF filter (one run per gamma)."""
    return METHODS[name].filtered


def make_method(name: str, cell: Cell) -> Method:
    """The method ``name`` configured for ``cell``.

    Raises:
        KeyError: unknown name (the cell schema refuses unknown names first).
        NotApplicableError: the method cannot run on this cell (says why).
    """
    method = METHODS[name].build(cell)
    assert method.name == name and method.filtered == METHODS[name].filtered
    return method
