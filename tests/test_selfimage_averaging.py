"""Weight averaging of the online-learned networks (docs/architecture.md, "Weight averaging")."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments.learning import LearningConfig
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.averaging import (
    average_into,
    averaging_weight,
    weights_bytes,
    with_weights,
)
from bodyimage.selfimage.body_image import BodyImage


@pytest.fixture(scope="module")
def image():
    return BodyImage.untrained(RobotModel(), seed=3)


def _perturbed(image: BodyImage, seed: int) -> BodyImage:
    out = image.copy()
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for net in out.networks.values():
            for p in net.parameters():
                p.add_(0.1 * torch.randn(p.shape, generator=gen, dtype=p.dtype))
    out.mark_changed()
    return out


def test_the_average_is_the_mean_of_the_iterates_then_an_exponential_one():
    assert [averaging_weight(k, 3) for k in (1, 2, 3, 4, 10)] == [1.0, 0.5, 1 / 3, 1 / 3, 1 / 3]
    with pytest.raises(InvalidInputError, match="window"):
        averaging_weight(1, 0)


def test_averaging_three_iterates_gives_their_mean_and_moves_the_predictions(image):
    iterates = [_perturbed(image, s) for s in (1, 2, 3)]
    average = iterates[0].copy()
    lengths = np.full((1, len(image.robot.muscle_names)), 0.3)  # m
    tensions = np.full_like(lengths, 20.0)  # N
    before = average.joint_angles_qpos(lengths, tensions)
    for k, trained in enumerate(iterates[1:], start=2):
        average_into(average, trained, averaging_weight(k, window=10))
    for name, net in average.networks.items():
        for key, param in net.named_parameters():
            mean = sum(dict(it.networks[name].named_parameters())[key] for it in iterates) / 3
            torch.testing.assert_close(param, mean)
    # The control path's cached NumPy networks see the new weights.
    assert not np.allclose(average.joint_angles_qpos(lengths, tensions), before)
    with pytest.raises(InvalidInputError, match="weight"):
        average_into(average, iterates[0], 1.5)


def test_trained_weights_round_trip_through_a_checkpoint_payload(image):
    trained = _perturbed(image, 7)
    back = with_weights(image, weights_bytes(trained))
    for name, net in back.networks.items():
        for key, value in net.state_dict().items():
            torch.testing.assert_close(value, trained.networks[name].state_dict()[key])
    with pytest.raises(InvalidInputError, match="average_window"):
        LearningConfig(average_window=-1)
