"""Group networks of every type: the NumPy snapshot and Jacobians agree with the torch network;
a body image of any type saves, loads and names its type."""

import json
import re

import numpy as np
import pytest
import torch

from bodyimage.exceptions import BodyImageMismatchError, UnknownNameError
from bodyimage.selfimage import BodyImage, GroupSamples, Normalisation
from bodyimage.selfimage.network import NETWORK_TYPES, GroupNetwork, network_type

KINDS = sorted(NETWORK_TYPES)


def _random_net(seed: int = 0, kind: str = "one-hidden-layer") -> GroupNetwork:
    rng = np.random.default_rng(seed)
    lengths = rng.normal(0.2, 0.02, (500, 6))
    samples = GroupSamples(lengths, rng.uniform(10, 300, (500, 6)), rng.normal(0, 0.3, (500, 3)))
    norm = Normalisation.fit(samples, np.array([[-1.0, 1.0], [-0.5, 0.5], [-2.0, 0.0]]))
    torch.manual_seed(seed)
    net = network_type(kind)(6, 3, 16, norm)
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0, 0.5)
    return net


def test_normalisation_whitens_lengths():
    rng = np.random.default_rng(1)
    mix = rng.normal(size=(4, 6))
    lengths = 0.3 + 0.01 * rng.normal(size=(2000, 4)) @ mix  # rank 4 in 6 dimensions
    s = GroupSamples(lengths, rng.uniform(10, 300, lengths.shape), np.zeros((2000, 2)))
    norm = Normalisation.fit(s, np.array([[-1.0, 1.0], [0.0, 2.0]]))
    z = (np.hstack([s.lengths, s.tensions]) - norm.input_mean) @ norm.input_transform.T
    cov = np.cov(z[:, :6].T)
    top = np.sort(np.linalg.eigvalsh(cov))[-4:]
    np.testing.assert_allclose(top, 1.0, atol=1e-6)
    np.testing.assert_allclose(z[:, 6:].std(axis=0), 1.0, atol=1e-9)
    np.testing.assert_allclose(norm.output_centre, [0.0, 1.0])
    np.testing.assert_allclose(norm.output_scale, [1.0, 1.0])


@pytest.mark.parametrize("kind", KINDS)
def test_numpy_snapshot_matches_torch_forward_and_jacobian(kind):
    net = _random_net(kind=kind)
    fast = net.to_numpy()
    rng = np.random.default_rng(2)
    lengths = rng.normal(0.2, 0.02, (20, 6))
    tensions = rng.uniform(10, 300, (20, 6))
    with torch.no_grad():
        want = net(torch.as_tensor(lengths), torch.as_tensor(tensions)).numpy()
    np.testing.assert_allclose(fast.angles(lengths, tensions), want, atol=1e-12)
    for i in range(3):
        angles, jac = fast.angles_and_jacobian(lengths[i], tensions[i])
        np.testing.assert_allclose(angles, want[i], atol=1e-12)
        eps = 1e-7
        base = fast.angles(lengths[i], tensions[i])
        fd = np.stack(
            [(fast.angles(lengths[i] + eps * e, tensions[i]) - base) / eps for e in np.eye(6)],
            axis=1,
        )
        np.testing.assert_allclose(jac, fd, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("kind", KINDS)
def test_body_image_jacobian_matches_numpy(robot, kind):
    image = BodyImage.untrained(robot, hidden=8, seed=3, network=kind)
    rng = np.random.default_rng(4)
    for name, g in robot.groups.items():
        m = len(g.muscles)
        lengths = rng.normal(0.2, 0.02, (5, m))
        tensions = rng.uniform(10, 300, (5, m))
        jac = image.jacobian(name, lengths, tensions)
        assert jac.shape == (5, len(g.joints), m)
        fast = image.numpy_networks()[name]
        for i in range(5):
            np.testing.assert_allclose(
                jac[i], fast.angles_and_jacobian(lengths[i], tensions[i])[1], atol=1e-12
            )


def test_numpy_snapshot_follows_weight_changes(robot):
    image = BodyImage.untrained(robot, hidden=8)
    before = image.numpy_networks()["left_arm"].b2.copy()
    with torch.no_grad():
        image.networks["left_arm"].output.bias += 0.1
    image.mark_changed()
    after = image.numpy_networks()["left_arm"].b2
    assert not np.allclose(before, after)


@pytest.mark.parametrize("kind", KINDS)
def test_a_saved_image_names_its_type_and_loads_as_it(robot, tmp_path, kind):
    image = BodyImage.untrained(robot, hidden=8, seed=5, network=kind)
    image.save(tmp_path)
    meta = json.loads((tmp_path / "body_image.json").read_text())
    assert {g["network"] for g in meta["groups"].values()} == {kind}
    back = BodyImage.load(tmp_path, robot)
    assert {type(n) for n in back.networks.values()} == {network_type(kind)}
    rng = np.random.default_rng(6)
    lengths = rng.normal(0.25, 0.01, robot.model.ntendon)
    tensions = rng.uniform(20, 200, robot.model.ntendon)
    for name, want in image.joint_angles(lengths, tensions).items():
        np.testing.assert_array_equal(back.joint_angles(lengths, tensions)[name], want)
    copied = back.copy()
    assert type(copied.networks["left_arm"]) is network_type(kind)


@pytest.mark.parametrize("kind, shown", [("transformer", "'transformer'"), (["a"], "\"['a']\"")])
def test_an_unknown_network_type_is_refused_by_name(robot, tmp_path, kind, shown):
    BodyImage.untrained(robot, hidden=8).save(tmp_path)
    path = tmp_path / "body_image.json"
    meta = json.loads(path.read_text())
    meta["groups"]["left_arm"]["network"] = kind
    path.write_text(json.dumps(meta))
    with pytest.raises(BodyImageMismatchError, match=re.escape(f"{shown}, which this version")):
        BodyImage.load(tmp_path, robot)
    with pytest.raises(UnknownNameError, match="transformer"):
        BodyImage.untrained(robot, hidden=8, network="transformer")


def test_a_file_from_before_types_were_named_is_the_papers_network(robot, tmp_path):
    BodyImage.untrained(robot, hidden=8).save(tmp_path)
    path = tmp_path / "body_image.json"
    meta = json.loads(path.read_text())
    for group in meta["groups"].values():
        del group["network"]
    path.write_text(json.dumps(meta))
    image = BodyImage.load(tmp_path, robot)
    assert {n.kind for n in image.networks.values()} == {"one-hidden-layer"}
