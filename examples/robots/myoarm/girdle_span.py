"""Which girdle joints of MyoArm its muscles can drive on their own (README.md, "With the paper's
ratio").

A ratio rhythm pairs a scapula joint the model does not couple, so that joint becomes one of
the group's independent joints, and a description is refused unless the group's muscles
positively span its independent joints at keyframe ``initial`` (docs/robot.md, "Checks"). This
script takes the moment arms of ``myoarm.xml`` (``write_model.py``) at ``initial`` and, for each
set of girdle joints set free (each one's unrot joint following it by −1, as
``write_model.py --girdle free`` does for all five), folds the others in by the chain rule,
either following ``shoulder_elv_r`` by the model's coefficients (``model``) or held (``held``),
and says whether the 32 muscles positively span the result: what the description check would
say of that model.

Usage: ``python girdle_span.py [--model myoarm.xml]``.
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from pathlib import Path

import numpy as np

from bodyimage.robot.model import RobotModel
from bodyimage.robot.tendons import moment_arms_at, positively_spans

HERE = Path(__file__).resolve().parent
GIRDLE = ("sternoclavicular_r2_r", "sternoclavicular_r3_r", "acromioclavicular_r2_r",
          "acromioclavicular_r3_r", "acromioclavicular_r1_r")  # fmt: skip
#: The table's short names of :data:`GIRDLE`.
SHORT = {g: g[0] + "c" + g[-3] for g in GIRDLE}


def spans(robot: RobotModel, free: tuple[str, ...], rest: str) -> tuple[int, bool]:
    """(rank, positively spans) of the group's moment arms with ``free`` girdle joints
    independent and the others ``rest`` (``model`` or ``held``)."""
    group = robot.groups["arm"]
    rows = moment_arms_at(robot.model, robot.keyframe("initial"))[robot.muscle_index(group.muscles)]
    col = {j: rows[:, robot.qpos_index(j)[0]] for j in group.joints}
    ties = {c.joint: c for c in robot.couplings("right")}
    unrot = {  # the girdle joint's unrot joint: same partner, the negative coefficients
        g: u
        for u, c in ties.items()
        for g in GIRDLE
        if c.partner == ties[g].partner
        and c.coefficients == tuple(-x for x in ties[g].coefficients)
    }
    assert len(unrot) == len(GIRDLE), unrot
    coords = {j: col[j].copy() for j in group.joints if j not in ties}
    for c in ties.values():
        if c.joint not in GIRDLE and c.joint not in unrot.values():
            coords[c.partner] += c.slope(0.0) * col[c.joint]  # shoulder1_r2_r: linear
    for g in GIRDLE:
        both = col[g] - col[unrot[g]]  # the girdle joint and its unrot joint (−1 × it)
        if g in free:
            coords[g] = both
        elif rest == "model":
            coords[ties[g].partner] += ties[g].coefficients[1] * both
    arms = np.column_stack(list(coords.values()))
    return int(np.linalg.matrix_rank(arms)), positively_spans(arms)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=HERE / "myoarm.xml")
    args = parser.parse_args()
    text = (HERE / "myoarm.toml").read_text()
    with tempfile.TemporaryDirectory() as folder:  # myoarm.toml on the given model file
        description = Path(folder) / "myoarm.toml"
        description.write_text(text.replace('"myoarm.xml"', f'"{args.model.resolve()}"'))
        robot = RobotModel.from_file(description)
    assert all(c.linear for c in robot.couplings("right"))
    print(", ".join(f"{v} = {k}" for k, v in SHORT.items()))
    print(f"{'free girdle joints':24s} {'joints':>6s}  rest=model  rest=held")
    for k in range(len(GIRDLE) + 1):
        for free in itertools.combinations(GIRDLE, k):
            (rank, model), (_, held) = spans(robot, free, "model"), spans(robot, free, "held")
            names = " ".join(SHORT[g] for g in free) or "(none)"
            print(f"{names:24s} {7 + k:6d}  {model!s:>10s}  {held!s:>9s}"
                  f"{'' if rank == 7 + k else f'  rank {rank}'}")  # fmt: skip


if __name__ == "__main__":
    main()
