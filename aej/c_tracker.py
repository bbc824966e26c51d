"""The C sources of the exported Tracker (``aej.export`` fills them in for a robot).

``aej_<robot>_tracker.h`` / ``.c``: ``aej_tracker_init``, ``aej_tracker_step`` and
``aej_tracker_reset`` over a caller's ``aej_tracker`` struct, which holds the state and every
work buffer: a step allocates nothing. A step is the Python ``aej.Tracker``'s step of the
same method, one target at a time:

- ``adaptive`` (its steered method): at the first step, the coefficients start from the
  box's best at the start posture (the global pass: the near-best candidates, the nearest
  the fixed coefficients); every step calls the steered point from the previous posture and
  coefficients; a point the call leaves short goes on from its iterate with the coefficients
  and the level its start fixed held, within ``max_iterations``; a point not reached, or
  whose step moves a joint by more than its whole range, falls back to the step split into
  2, 4, ... ``max_substeps`` sub-steps, then to plain RMC with the previous and the fixed
  coefficients;
- ``fixed``: the fixed coefficients' point and its continuation;
- ``pinv``, ``dls``, ``nullspace``: the classic solver's point and its pseudoinverse
  continuation (``aej.methods.baselines``).

Cyclicity online as the Python Tracker keeps it: a period found in the targets (or given,
``period``) gives adaptive the period lock (``aej.methods.lock``, join: its closing and
locked points in C); a step whose target, starting posture and coefficients equal an
earlier step's returns that step's answer. A posture outside the joint limits is refused
(the step returns 1, its reason in ``reason``, the state unchanged), where the Python Tracker
first looks for one inside them near it. With a tick ``dt``, a step faster than a joint's
velocity limit is solved again without a self-motion (plain RMC, the coefficients held), and
refused where that too is too fast, as in Python.
"""

from importlib import resources
from string import Template


def _template(name: str) -> Template:
    """One of the C sources in ``aej/c/``, its ``${...}`` fields to be filled in."""
    return Template((resources.files("aej") / "c" / f"{name}.template").read_text())


TRACKER_H = _template("tracker.h")
TRACKER_C = _template("tracker.c")
EXAMPLE = _template("example.c")
