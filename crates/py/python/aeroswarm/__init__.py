"""aeroswarm for Python: drone-swarm formations, certified plans, a fast simulator.

- ``pattern(spec, drones)``: a formation's points as an ``(n, 3)`` array (metres, ENU);
- ``load_show(path)``: a show file checked as ``aeroswarm validate`` checks it (``ShowError``
  lists every problem with its file, line and column);
- ``plan_show(path)`` / ``open_plan(dir)``: a ``Plan`` with sampled positions and its
  continuous-time separation certificate; ``assign(drones, slots)``: the planner's exact
  assignment;
- ``Fleets``: many fleets stepped in one call (point mass or quadrotor), the core of the
  Gymnasium and PettingZoo environments in ``aeroswarm.env``;
- ``auction``, ``allocate_optimal``, ``cbba``: task allocation.

Units are SI; the world frame is ENU (x east, y north, z up; REP 103).
"""
import json as _json
import os as _os

from . import _aeroswarm
from ._aeroswarm import (
    Fleets,
    Plan,
    PlanError,
    Show,
    ShowError,
    __version__,
    allocate_optimal,
    assign,
    auction,
    cbba,
    load_show,
    open_plan,
    plan_show,
)

__all__ = [
    "Fleets",
    "Plan",
    "PlanError",
    "Show",
    "ShowError",
    "__version__",
    "allocate_optimal",
    "assign",
    "auction",
    "cbba",
    "load_show",
    "open_plan",
    "pattern",
    "plan_show",
]


def pattern(spec, drones, base_dir=None):
    """The points of a pattern for ``drones`` drones: an ``(n, 3)`` float array (m).

    ``spec`` is the show format's pattern table, as a dict (``{"kind": "circle", "radius":
    5.0}``) or its JSON text; files it names are read from ``base_dir`` (default: here).
    Raises ``ValueError`` with what is wrong.
    """
    if isinstance(drones, bool) or not isinstance(drones, int) and not hasattr(drones, "__index__"):
        raise TypeError(f"drones must be a whole number, got {drones!r}")
    text = spec if isinstance(spec, str) else _json.dumps(spec, allow_nan=False)
    base = None if base_dir is None else _os.fspath(base_dir)
    return _aeroswarm.pattern(text, drones.__index__(), base)
