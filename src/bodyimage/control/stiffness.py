"""Muscle stiffness control: muscle-length commands that give way to tension errors.

Length control alone over-determines a redundant musculoskeletal joint: with stiff wires, small
length errors leave some muscles slack and others pulling hard. Kengoro's muscle units therefore
run a stiffness loop (Kawaharazuka et al.): each muscle tracks

    l_cmd = l* + (t_measured − t*) / k

so it behaves as a spring of stiffness ``k`` about (l*, t*) — softer than the wire, taut, and
near its planned tension. The loop sees only measured tensions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.exceptions import InvalidInputError


@dataclass
class MuscleStiffnessControl:
    """Per-muscle virtual stiffness around a length and tension target.

    Attributes:
        stiffness: virtual stiffness k, N/m (2000 N/m = 2 N/mm; Dyneema wires are ~20x stiffer).
        max_offset: largest length correction, m (keeps a bad tension reading from unwinding a
            wire far).
    """

    stiffness: float = 2000.0
    max_offset: float = 0.02

    def __post_init__(self) -> None:
        if not self.stiffness > 0 or not self.max_offset > 0:
            raise InvalidInputError("stiffness and max_offset must be positive.")

    def lengths(
        self, target_lengths: np.ndarray, target_tensions: np.ndarray, tensions: np.ndarray
    ) -> np.ndarray:
        """Length commands (m) for the current measured ``tensions`` (N)."""
        offset = (np.asarray(tensions) - np.asarray(target_tensions)) / self.stiffness
        return np.asarray(target_lengths) + np.clip(offset, -self.max_offset, self.max_offset)
