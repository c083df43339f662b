"""The hands' squeeze on the rim: an operator's setting, its default and its range.

Apart from the hands themselves (``sim/hand.py``, which turns a squeeze into the finger motor's
torque) so that the command line can name them without importing MuJoCo.
"""

from __future__ import annotations

import math

from bodyimage.exceptions import InvalidInputError

#: The default squeeze, N at the finger pad: a Kengoro-class finger drive (``sim/hand.py``).
FINGER_SQUEEZE = 25.0
#: The squeezes an operator can set (N at the pad), the bounds of ``--grip-squeeze``. The drive is
#: a current limit the operator chooses, so any squeeze the motor can give is a setting: above,
#: a 12-13 mm DC motor's stall torque is about 1.5-2 times its rated one (maxon and Faulhaber
#: data sheets of that size), so through the same 160:1 and lever at most ~40 N; below, under
#: ~5 N the squeeze is no more than the hand's own weight (0.4 kg, 3.9 N) and the friction
#: it gives (μ ΣN ≈ 9 N along the rim) holds no steering load.
GRIP_SQUEEZE_RANGE = (5.0, 40.0)


def check_squeeze(squeeze: float) -> float:
    """``squeeze`` (N) as a float if the finger motor can be set to it.

    Raises:
        InvalidInputError: not a number inside :data:`GRIP_SQUEEZE_RANGE`.
    """
    lo, hi = GRIP_SQUEEZE_RANGE
    ok = isinstance(squeeze, (int, float)) and not isinstance(squeeze, bool)
    if not (ok and math.isfinite(squeeze) and lo <= squeeze <= hi):
        raise InvalidInputError(
            f"grip squeeze must be a force in [{lo:g}, {hi:g}] N (what the finger motor can be "
            f"set to, sim/squeeze.py); got {squeeze!r}."
        )
    return float(squeeze)
