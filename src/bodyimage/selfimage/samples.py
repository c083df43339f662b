"""GroupSamples: (muscle length, tension, joint angle) samples of one muscle group."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.exceptions import InvalidInputError


@dataclass(frozen=True)
class GroupSamples:
    """Samples of one muscle group: inputs and target of its body-image network.

    Attributes:
        lengths: muscle lengths, shape (N, n_muscles), m, in the group's muscle order.
        tensions: muscle tensions, shape (N, n_muscles), N.
        angles: joint angles, shape (N, n_joints), rad, in the group's joint order.
    """

    lengths: np.ndarray
    tensions: np.ndarray
    angles: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.lengths)
        if (
            self.lengths.ndim != 2
            or self.tensions.shape != self.lengths.shape
            or self.angles.ndim != 2
            or len(self.angles) != n
        ):
            raise InvalidInputError(
                "GroupSamples needs lengths and tensions of shape (N, n_muscles) and angles of "
                f"shape (N, n_joints); got {self.lengths.shape}, {self.tensions.shape}, "
                f"{self.angles.shape}."
            )

    def __len__(self) -> int:
        return len(self.lengths)

    def take(self, index: np.ndarray) -> GroupSamples:
        """The samples at ``index`` (integer or boolean array)."""
        return GroupSamples(self.lengths[index], self.tensions[index], self.angles[index])

    @staticmethod
    def concatenate(parts: list[GroupSamples]) -> GroupSamples:
        """All samples of ``parts`` in order (parts must be non-empty)."""
        return GroupSamples(
            np.concatenate([p.lengths for p in parts]),
            np.concatenate([p.tensions for p in parts]),
            np.concatenate([p.angles for p in parts]),
        )
