"""Open joints that translate and wire guides that give: what a geometric model does not know."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bodyimage.robot.description import kengoro_description
from bodyimage.robot.model import SIDES
from bodyimage.sim.deform import build_plant_spec
from bodyimage.sim.joint_play import STIFFNESS_LOGSTD, slide_joint_name
from bodyimage.sim.plant import Plant
from bodyimage.sim.routes import GUIDE_STIFFNESS, GUIDE_STIFFNESS_LOGSTD, GUIDE_STOP

#: Kengoro's left glenohumeral joint as its description declares it.
GLENOHUMERAL = next(e for e in kengoro_description().joint_play if e.body == "left_upper_arm")
GLENOHUMERAL_SHEAR = GLENOHUMERAL.slides[0][2]  # x: across the glenoid face, N/m
GLENOHUMERAL_STOP = GLENOHUMERAL.stop


def _slides(model: mujoco.MjModel) -> list[str]:
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
        and "_slide_" in mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
    ]


def test_open_joints_translate_before_they_rotate_and_only_on_a_real_robot():
    spec, report = build_plant_spec(4, wheel="none")
    model = spec.compile()
    want = {
        slide_joint_name(f"{s}_{b}", a)
        for s in SIDES
        for b in ("upper_arm", "scapula")
        for a in "xyz"
    }
    assert set(_slides(model)) == want == set(report.joint_play)
    # The slides come first in their body: the centre of rotation moves in the parent's frame.
    for side in SIDES:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_upper_arm")
        first = model.body_jntadr[body]
        kinds = model.jnt_type[first : first + model.body_jntnum[body]]
        assert list(kinds) == [mujoco.mjtJoint.mjJNT_SLIDE] * 3 + [mujoco.mjtJoint.mjJNT_HINGE] * 3
        roll = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_shoulder_roll")
        assert model.jnt_range[roll, 1] == pytest.approx(np.radians(90.0))  # kept in rad
    ideal_spec, ideal = build_plant_spec(4, severity=0.0, wheel="none")
    assert not _slides(ideal_spec.compile()) and not ideal.joint_play and ideal.guides is None


def test_joint_play_compliance_scales_with_severity():
    _, one = build_plant_spec(6, severity=1.0, wheel="none")
    _, two = build_plant_spec(6, severity=2.0, wheel="none")
    name = slide_joint_name("left_upper_arm", "x")
    k1, k2 = one.joint_play[name]["stiffness"], two.joint_play[name]["stiffness"]
    z = np.log(k1 / GLENOHUMERAL_SHEAR) / STIFFNESS_LOGSTD
    assert abs(z) < 5
    assert k2 == pytest.approx(GLENOHUMERAL_SHEAR * np.exp(2 * STIFFNESS_LOGSTD * z) / 2)
    assert one.joint_play[name]["stop"] == two.joint_play[name]["stop"] == GLENOHUMERAL_STOP
    zg = np.log(one.guides.stiffness / GUIDE_STIFFNESS) / GUIDE_STIFFNESS_LOGSTD
    np.testing.assert_allclose(
        two.guides.stiffness, GUIDE_STIFFNESS * np.exp(2 * GUIDE_STIFFNESS_LOGSTD * zg) / 2
    )


@pytest.fixture(scope="module")
def settled_plant():
    plant = Plant(2, wheel="none")
    plant.initial_posture()
    return plant


def test_humeral_head_moves_a_few_mm_under_the_muscles_pull(settled_plant):
    m, d = settled_plant.physics
    for side in SIDES:
        shift = [
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]]
            for n in (slide_joint_name(f"{side}_upper_arm", a) for a in "xyz")
        ]
        norm = float(np.linalg.norm(shift))
        assert 0.1e-3 < norm < GLENOHUMERAL_STOP * np.sqrt(3), (side, shift)


def test_guides_sit_on_the_path_and_give_with_the_tension(settled_plant):
    plant = settled_plant
    guides, (m, d) = plant.guides, plant.physics
    points, sites = guides.path_points()
    np.testing.assert_allclose(points, d.site_xpos[sites], atol=1e-12)
    assert np.all(np.linalg.norm(guides.shift, axis=1) <= GUIDE_STOP + 1e-12)
    moved = np.linalg.norm(guides.shift, axis=1)
    assert np.median(moved) > 0.1e-3  # loaded at ~40 N, the guides have given
    np.testing.assert_allclose(m.site_pos[guides.sites], guides.built + guides.shift)
    # More tension, more give: the deltoid guides under 150 N against 40 N.
    names = plant.muscle_names
    deltoid = [i for i, n in enumerate(names) if n.startswith("left_deltoid")]
    site_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{names[i]}_via") for i in deltoid]
    rows = [int(np.flatnonzero(guides.sites == s)[0]) for s in site_ids]
    before = np.linalg.norm(guides.shift[rows], axis=1).copy()
    tensions = np.full(len(names), 40.0)
    tensions[deltoid] = 150.0
    plant.command_tensions(tensions)
    plant.step(0.5)
    after = np.linalg.norm(guides.shift[rows], axis=1)
    assert np.all(after > before + 0.2e-3), (before, after)
    guides.reset()
    np.testing.assert_allclose(m.site_pos[guides.sites], guides.built)
