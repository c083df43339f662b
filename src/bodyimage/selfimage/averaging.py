"""Weight averaging of the online-learned networks (Polyak–Ruppert averaging, then an EMA).

Online learning trains the networks on the newest teacher samples with a few dozen Adam steps
per update; the weights after the last update carry the noise of the last few dozen samples
(each about 1° off the truth), so two runs of one robot end with images that differ by more than
either run's teacher allows (docs/architecture.md, "Weight averaging"). An average of the
weights over the last updates keeps what they agree on. After update ``k`` the average moves
toward the trained weights by ``max(1/k, 1/window)``: the mean of all iterates up to ``window``
updates, an exponential moving average with that time constant after.

The average is what the robot uses (control, screening, evaluation, the saved image); the
trained ("fast") weights go on learning from where they are. Servo offsets are not averaged:
they are a running mean already (:mod:`bodyimage.selfimage.servo`).
"""

from __future__ import annotations

import io

import torch

from bodyimage.exceptions import InvalidInputError
from bodyimage.selfimage.body_image import BodyImage


def averaging_weight(updates: int, window: int) -> float:
    """How far the average moves toward the trained weights after update ``updates`` (≥ 1)."""
    if updates < 1 or window < 1:
        raise InvalidInputError(
            f"Weight averaging needs updates ≥ 1 and window ≥ 1; got {updates}, {window}."
        )
    return max(1.0 / updates, 1.0 / window)


def average_into(average: BodyImage, trained: BodyImage, weight: float) -> None:
    """``average ← average + weight · (trained − average)``, every network parameter, in place.

    Both images must have the same networks (``trained`` a copy of ``average`` that learned).
    """
    if not 0.0 <= weight <= 1.0:
        raise InvalidInputError(f"Averaging weight must lie in [0, 1]; got {weight}.")
    with torch.no_grad():
        for name, net in average.networks.items():
            other = dict(trained.networks[name].named_parameters())
            for key, param in net.named_parameters():
                param.lerp_(other[key].to(param.dtype), weight)
    average.mark_changed()


def weights_bytes(image: BodyImage) -> bytes:
    """The networks' weights of ``image`` as bytes (a torch state dict), for a checkpoint."""
    buf = io.BytesIO()
    torch.save(image.state_dict(), buf)
    return buf.getvalue()


def with_weights(template: BodyImage, payload: bytes) -> BodyImage:
    """A copy of ``template`` with the weights of :func:`weights_bytes`'s ``payload``."""
    state = torch.load(io.BytesIO(payload), weights_only=True)
    out = template.copy()
    for name, net in out.networks.items():
        prefix = f"{name}."
        sub = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
        try:
            net.load_state_dict(sub)
        except RuntimeError as exc:
            raise InvalidInputError(f"Saved weights do not fit group {name!r}: {exc}") from exc
    out.mark_changed()
    return out
