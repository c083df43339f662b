"""A robot whose muscles wrap over geometry: the geometric muscle model takes MuJoCo's own tendon
lengths and Jacobian (spheres, cylinders, side sites), checked against mj_tendon and finite
differences (issue 28, part 1). Kengoro's straight tendons keep their fast path."""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.sim import Plant

OTHER = Path(__file__).resolve().parent / "data" / "other_robot"

#: The second test robot with its elbow extensor wrapped over a cylinder at the elbow (on the
#: elbow's axis, radius 2 cm, a side site behind it) instead of its via point, and its flexor
#: over a sphere on the upper arm.
WRAPS = [
    (
        '<site name="extensor_via" pos="-0.024 0 -0.25"/>',
        '<geom name="elbow_wrap" type="cylinder" size="0.02 0.03" pos="0 0 -0.26" '
        'zaxis="0 1 0" contype="0" conaffinity="0" mass="0"/>\n'
        '          <site name="extensor_side" pos="-0.04 0 -0.26"/>\n'
        '          <geom name="biceps_wrap" type="sphere" size="0.015" pos="0.02 0 -0.2" '
        'contype="0" conaffinity="0" mass="0"/>\n'
        '          <site name="flexor_side" pos="0.05 0 -0.2"/>',
    ),
    (
        '<site site="extensor_origin"/><site site="extensor_via"/>',
        '<site site="extensor_origin"/><geom geom="elbow_wrap" sidesite="extensor_side"/>',
    ),
    (
        '<site site="flexor_origin"/><site site="flexor_insertion"/>',
        '<site site="flexor_origin"/><geom geom="biceps_wrap" sidesite="flexor_side"/>'
        '<site site="flexor_insertion"/>',
    ),
]


@pytest.fixture(scope="module")
def wrapped(tmp_path_factory) -> RobotModel:
    folder = tmp_path_factory.mktemp("wrapped")
    shutil.copy(OTHER / "other.toml", folder / "other.toml")
    xml = (OTHER / "other.xml").read_text()
    for old, new in WRAPS:
        assert xml.count(old) == 1, old
        xml = xml.replace(old, new)
    (folder / "other.xml").write_text(xml)
    return RobotModel.from_file(folder / "other.toml")


def _postures(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    lim = robot.joint_limits()
    rng = np.random.default_rng(seed)
    return rng.uniform(lim[:, 0] + 0.05, lim[:, 1] - 0.05, (n, len(lim)))


def test_a_wrapping_robot_is_accepted_and_its_lengths_are_mujocos(wrapped):
    geo = GeometricMuscleModel(wrapped)
    assert geo.wraps
    q = _postures(wrapped, 20, 0)
    lengths = geo.lengths(q)
    m, d = wrapped.model, mujoco.MjData(wrapped.model)
    for i in range(len(q)):
        d.qpos[:] = q[i]
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(lengths[i], d.ten_length, rtol=0, atol=1e-12)
    # The wraps are active: the extensor is longer than its straight line over the elbow.
    t = wrapped.muscle_index(("extensor",))[0]
    straight = np.empty(len(q))
    for i in range(len(q)):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        a = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "extensor_origin")]
        b = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "extensor_insertion")]
        straight[i] = np.linalg.norm(a - b)
    assert np.any(lengths[:, t] > straight + 1e-3)


def test_moment_arms_over_wraps_are_the_lengths_derivative(wrapped):
    geo = GeometricMuscleModel(wrapped)
    eps = 1e-6
    for q in _postures(wrapped, 5, 1):
        _, arms = geo.lengths_and_moment_arms(q)
        fd = np.stack(
            [
                -(geo.lengths(q + eps * e) - geo.lengths(q - eps * e)) / (2 * eps)
                for e in np.eye(len(q))
            ],
            axis=1,
        )
        np.testing.assert_allclose(arms, fd, atol=1e-6)


def test_kengoros_straight_tendons_keep_the_fast_path(robot):
    geo = GeometricMuscleModel(robot)
    assert not geo.wraps  # site-to-site segments from the sites' positions alone
    d = mujoco.MjData(robot.model)
    for q in _postures(robot, 5, 2):
        d.qpos[:] = q
        mujoco.mj_forward(robot.model, d)
        np.testing.assert_allclose(geo.lengths(q), d.ten_length, atol=1e-12)


def test_the_simulated_robot_keeps_a_models_own_wraps(wrapped):
    """The simulated robot rebuilds every muscle with its wires, via-point offsets and guides,
    and keeps the model's own wrapping surfaces in the path: at each guide the path passes
    the guide's site, whichever wraps are engaged before and after it."""
    plant = Plant(0, wheel="none", robot=wrapped, task="reach")
    m, d = plant.physics
    for muscle, geom in (("flexor", "biceps_wrap"), ("extensor", "elbow_wrap")):
        t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, muscle)
        path = range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, m.wrap_objid[k]) for k in path
                 if m.wrap_type[k] != mujoco.mjtWrap.mjWRAP_SITE]  # fmt: skip
        assert names == [geom]
    plant.step(0.2)
    points, sites = plant.guides.path_points()
    np.testing.assert_allclose(points, d.site_xpos[sites], atol=1e-12)


def _with_pulley(folder: Path) -> Path:
    """The second test robot with its flexor split by a pulley (a branching tendon)."""
    shutil.copy(OTHER / "other.toml", folder / "other.toml")
    xml = (OTHER / "other.xml").read_text()
    old = '<site site="flexor_origin"/><site site="flexor_insertion"/>'
    new = ('<site site="flexor_origin"/><site site="flexor_insertion"/><pulley divisor="2"/>'
           '<site site="flexor_origin"/><site site="flexor_insertion"/>')  # fmt: skip
    assert xml.count(old) == 1
    (folder / "other.xml").write_text(xml.replace(old, new))
    return folder / "other.toml"


@pytest.mark.parametrize("command", ["learn", "steer"])
def test_the_simulated_robot_refuses_a_pulley_before_it_pretrains(tmp_path, command):
    """A muscle the simulated robot cannot rebuild (a pulley: a branching tendon) is refused by
    ``learn`` and ``steer`` in one line naming the file and the muscle, before any pretraining
    (nothing is cached or written)."""
    toml = _with_pulley(tmp_path)
    cache, out = tmp_path / "cache", tmp_path / "out"
    args = ["--robot", str(toml), command, "--cache", str(cache), "-o", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    line = result.output.strip()
    assert "\n" not in line and str(tmp_path / "other.xml") in line
    assert "muscle 'flexor' has a pulley element" in line
    assert not cache.exists() and not out.exists()
    with pytest.raises(InvalidInputError, match="'flexor' has a pulley element"):
        Plant(0, wheel="none", robot=RobotModel.from_file(toml), task="reach")
