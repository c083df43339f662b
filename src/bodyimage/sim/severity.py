"""The simulated robot's severity: one number that scales every deformation together.

Its default, its limit and the check of a value, apart from the deformations themselves
(``sim/deform.py``) so that the command line can name them without importing MuJoCo.
"""

from __future__ import annotations

import math

from bodyimage.exceptions import InvalidInputError

#: The default severity. Every magnitude of ``sim/deform.py`` is a physical estimate for a
#: Kengoro-class robot and is what severity 1 means; the severity scales them together
#: (docs/architecture.md, 'Severity'). The scale was meant to be identified from the paper's
#: one observation of the real robot (with its geometric body image Kengoro's hand came off
#: the wheel soon after the start of the ±10° protocol; studies/identify_severity.py). It is
#: NOT identified: on this robot no plausible severity reproduces that observation on most
#: robots (docs/experiments.md, "Older results"), so the default stays at the physical estimates.
DEFAULT_SEVERITY = 1.0
#: Beyond this the magnitudes stop being a robot anyone would build (via points off by 2.5 cm).
MAX_SEVERITY = 5.0


def check_severity(severity: float) -> float:
    """``severity`` as a float, or a clear error if it is not in 0..MAX_SEVERITY."""
    try:
        value = float(severity)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"Severity must be a number between 0 (the ideal robot) and {MAX_SEVERITY:g}; got "
            f"{severity!r}."
        ) from None
    if not math.isfinite(value) or value < 0.0 or value > MAX_SEVERITY:
        raise InvalidInputError(
            f"Severity must be between 0 (the ideal robot) and {MAX_SEVERITY:g}; got {severity!r}. "
            f"{DEFAULT_SEVERITY:g} is the default robot (docs/architecture.md, 'Severity')."
        )
    return value
