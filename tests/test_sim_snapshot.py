"""Plant snapshots: a restored plant continues bit for bit like the captured one."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.sim.plant import Plant


def placed(wheel: str) -> Plant:
    plant = Plant(3, wheel=wheel)
    plant.initial_posture()
    return plant


def drive(plant: Plant, lengths: np.ndarray, seconds: float) -> None:
    plant.command_servos(np.full(6, 0.05))
    plant.command_lengths(lengths)
    plant.step(seconds)


@pytest.fixture(scope="module")
def mounted():
    """A plant on the wheel, moved a little: grips, creep and servo integrals all in use."""
    plant = placed("mounted")
    drive(plant, plant.sensors().lengths + 0.002, 0.3)
    return plant


def test_a_restored_plant_continues_bit_for_bit(mounted):
    snap = mounted.snapshot()
    copy = placed("mounted")
    copy.restore(snap)
    lengths = mounted.sensors().lengths
    copy.sensors()  # the same sensor draw on both (its generator is part of the state)
    for plant in (mounted, copy):
        drive(plant, lengths - 0.003, 0.4)
    a, b = mounted.sensors(), copy.sensors()
    assert a.time == b.time
    assert np.array_equal(a.lengths, b.lengths) and np.array_equal(a.tensions, b.tensions)
    after_a, after_b = mounted.snapshot(), copy.snapshot()
    assert [k for k in after_a if not np.array_equal(after_a[k], after_b[k])] == []
    assert np.array_equal(mounted.camera_image(160, 120), copy.camera_image(160, 120))
    assert np.any(after_a["plant._units.creep"] != 0)  # the wires' creep state is carried


def test_state_added_later_is_carried_or_the_snapshot_refused(mounted):
    """Nothing lists what to save: a new attribute of a unit is found by itself."""
    mounted.muscle_units.new_state = np.arange(3.0)
    try:
        snap = mounted.snapshot()
        copy = placed("mounted")
        with pytest.raises(InvalidInputError, match="plant._units.new_state only in the snapshot"):
            copy.restore(snap)
        copy.muscle_units.new_state = np.zeros(3)
        copy.restore(snap)
        assert np.array_equal(copy.muscle_units.new_state, np.arange(3.0))
    finally:
        del mounted.muscle_units.new_state


def test_a_snapshot_of_another_kind_of_plant_is_refused(mounted):
    with pytest.raises(InvalidInputError, match="does not fit this simulated robot"):
        placed("removed").restore(mounted.snapshot())
