"""GroupNetwork: the NumPy snapshot and Jacobians agree with the torch network."""

import numpy as np
import torch

from bodyimage.selfimage import BodyImage, GroupSamples, Normalisation
from bodyimage.selfimage.network import GroupNetwork


def _random_net(seed: int = 0) -> GroupNetwork:
    rng = np.random.default_rng(seed)
    lengths = rng.normal(0.2, 0.02, (500, 6))
    samples = GroupSamples(lengths, rng.uniform(10, 300, (500, 6)), rng.normal(0, 0.3, (500, 3)))
    norm = Normalisation.fit(samples, np.array([[-1.0, 1.0], [-0.5, 0.5], [-2.0, 0.0]]))
    torch.manual_seed(seed)
    net = GroupNetwork(6, 3, 16, norm)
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


def test_numpy_snapshot_matches_torch_forward_and_jacobian():
    net = _random_net()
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


def test_body_image_jacobian_matches_numpy(robot):
    image = BodyImage.untrained(robot, hidden=8, seed=3)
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
