"""Group networks: one muscle group's body image, muscle lengths and tensions to joint angles.

Paper §IV-B: a network with one hidden layer per group of functionally close muscles and joints.
:class:`GroupNetwork` is what the rest of the body image relies on (docs/architecture.md,
"Body-image networks"); the paper's network, :class:`OneHiddenLayer`, is one type of it and
:class:`TwoHiddenLayers` another. :data:`NETWORK_TYPES` names them: ``body_image.json`` records
each group's type, and a file naming an unknown one is refused by that name.

Inputs are the group's muscle lengths (m) and tensions (N), normalised by a stored affine map
(whitening of the lengths, which are strongly correlated, and standardisation of the tensions);
outputs are the group's joint angles (rad), de-normalised by the stored joint-range centre and
half-width. Stored and evaluated in float64: the inverse used for control needs sub-0.01°
consistency. Online updates train a float32 copy (``selfimage.learning``) and write it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
import torch

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.selfimage.samples import GroupSamples

DTYPE = torch.float64


def one_hidden_layer(
    z: torch.Tensor, w1: torch.Tensor, b1: torch.Tensor, w2: torch.Tensor, b2: torch.Tensor
) -> torch.Tensor:
    """The body image's map in normalised units, y = tanh(z W1 + b1) W2 + b2.

    The one definition of the network, used per group and stacked:

    - one group: z (..., n_in), W1 (n_in, hidden), b1 (hidden,), W2 (hidden, n_out), b2 (n_out,);
    - G groups trained together (``selfimage.learning``): z (G, N, n_in), W1 (G, n_in, hidden),
      b1 (G, 1, hidden), W2 (G, hidden, n_out), b2 (G, 1, n_out), zero-padded to the largest
      group.

    :class:`NumpyGroupNetwork` evaluates the same map in NumPy with the normalisation folded in.
    """
    return hidden_and_output(z, w1, b1, w2, b2)[1]


def hidden_and_output(
    z: torch.Tensor, w1: torch.Tensor, b1: torch.Tensor, w2: torch.Tensor, b2: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`one_hidden_layer`'s hidden activations tanh(z W1 + b1) and its output y."""
    if w1.dim() == 3:
        h = torch.tanh(torch.baddbmm(b1, z, w1))
        return h, torch.baddbmm(b2, h, w2)
    linear = torch.nn.functional.linear  # what torch.nn.Linear computes, bit for bit
    h = torch.tanh(linear(z, w1.T, b1))
    return h, linear(h, w2.T, b2)


#: The least spread (m, a standard deviation) whitening gives a direction of a group's muscle
#: lengths. A robot's measured lengths lie off its geometric model's by millimetres (wire
#: stretch, via points, calibration: 1-12 mm on MyoArm at the teacher's postures), so a
#: direction along which the geometric samples spread far less carries nothing the robot can
#: use, and whitening it to unit spread makes the network extrapolate steeply where the robot's
#: lengths are: MyoArm's 32 lengths over 7 joints spread 0-0.34 mm in their 5 smallest
#: directions, and its geometric image put the plane of elevation 20-60 deg from the teacher at
#: the measured lengths. 0.5 mm is below the smallest spread of Kengoro's groups (0.62 mm) and
#: Tern's (0.91 mm), whose networks it leaves as they were (examples/robots/myoarm/README.md).
LENGTH_SPREAD_FLOOR = 0.5e-3


@dataclass(frozen=True)
class Normalisation:
    """Affine normalisation of one group network.

    The network sees ``z = T (x − mean)`` with ``x = [lengths (m), tensions (N)]`` and returns
    ``θ = centre + scale ⊙ y`` (rad).

    Attributes:
        input_mean: mean of x, shape (2 n_muscles,).
        input_transform: T, shape (2 n_muscles, 2 n_muscles).
        output_centre: joint-angle centre, shape (n_joints,), rad.
        output_scale: joint-angle half-width, shape (n_joints,), rad.
    """

    input_mean: np.ndarray
    input_transform: np.ndarray
    output_centre: np.ndarray
    output_scale: np.ndarray

    @staticmethod
    def fit(
        samples: GroupSamples,
        joint_limits: np.ndarray,
        floor: float = 1e-8,
        spread_floor: float = LENGTH_SPREAD_FLOOR,
    ) -> Normalisation:
        """Normalisation from training samples and the group's joint limits (n_joints, 2) in rad.

        Lengths are whitened (PCA, eigenvalues floored at ``floor`` times the largest, and at
        ``spread_floor`` squared, m²; :data:`LENGTH_SPREAD_FLOOR`): muscle lengths of a
        group lie near a manifold of the joint dimension, and whitening gives the optimiser a
        well-conditioned input. Tensions are standardised per muscle.
        """
        n = samples.lengths.shape[1]
        x = np.hstack([samples.lengths, samples.tensions])
        mean = x.mean(axis=0)
        w, v = np.linalg.eigh(np.cov(samples.lengths.T))
        w = np.maximum(np.maximum(w, w.max() * floor), spread_floor**2)
        transform = np.zeros((2 * n, 2 * n))
        transform[:n, :n] = (v / np.sqrt(w)) @ v.T
        transform[n:, n:] = np.diag(1.0 / np.maximum(samples.tensions.std(axis=0), 1e-9))
        lim = np.asarray(joint_limits, dtype=float)
        return Normalisation(
            mean, transform, 0.5 * (lim[:, 0] + lim[:, 1]), 0.5 * (lim[:, 1] - lim[:, 0])
        )

    def as_dict(self) -> dict[str, list]:
        """JSON-ready lists."""
        return {
            "input_mean": self.input_mean.tolist(),
            "input_transform": self.input_transform.tolist(),
            "output_centre": self.output_centre.tolist(),
            "output_scale": self.output_scale.tolist(),
        }


#: The most joints of a group sized at its type's default (:meth:`GroupNetwork.sized_hidden`).
SIZED_JOINTS = 4


def sized_to_group(value: int, n_joints: int) -> int:
    """``value`` (a size for a group of up to :data:`SIZED_JOINTS` joints, as Kengoro's are) for
    a group of ``n_joints``: the same up to that, in proportion to the joints beyond (hidden
    units, :meth:`GroupNetwork.sized_hidden`; training postures, ``pretrain.sized_samples``)."""
    return int(value) * max(SIZED_JOINTS, int(n_joints)) // SIZED_JOINTS


class GroupNetwork(torch.nn.Module):
    """The interface of a group network: (lengths, tensions) of a group to its joint angles.

    What every type shares: the normalisation, stored as buffers so that the plain state dict
    holds everything, and the map ``θ = centre + scale ⊙ f(T (x − mean))``. A type defines the
    normalised map ``f`` (:meth:`forward_normalised`), its initial weights
    (:meth:`initialise`) and the NumPy snapshot control inverts (:meth:`to_numpy`, a
    :class:`NumpyNetwork`). Online learning trains :meth:`parameters` (in their order) through
    :meth:`forward_normalised`; the paper's type also has a stacked fast path there.

    Args:
        n_muscles: muscles in the group.
        n_joints: joints in the group.
        hidden: hidden units (of each hidden layer).
        normalisation: the affine input/output maps (identity if None).
    """

    #: The type's name in :data:`NETWORK_TYPES` and in ``body_image.json``.
    kind: ClassVar[str] = ""
    #: What the type is, in words (``--network`` help, docs).
    description: ClassVar[str] = ""
    #: Hidden units (of each hidden layer) unless told otherwise: what a group of up to
    #: :data:`SIZED_JOINTS` joints gets (Kengoro's have 3 and 4).
    default_hidden: ClassVar[int] = 64

    @classmethod
    def sized_hidden(cls, n_joints: int) -> int:
        """The hidden units (of each hidden layer) of a group of ``n_joints`` joints: the
        type's default up to :data:`SIZED_JOINTS` joints, in proportion to the joints beyond
        (Kengoro's groups keep the default; a six-joint group of the paper's type gets 96)."""
        return sized_to_group(cls.default_hidden, n_joints)

    def __init__(
        self, n_muscles: int, n_joints: int, hidden: int, normalisation: Normalisation | None = None
    ):
        super().__init__()
        self.n_muscles, self.n_joints, self.hidden_size = n_muscles, n_joints, hidden
        self.build_layers()
        if normalisation is None:
            normalisation = Normalisation(
                np.zeros(2 * n_muscles),
                np.eye(2 * n_muscles),
                np.zeros(n_joints),
                np.ones(n_joints),
            )
        self.register_buffer("input_mean", torch.zeros(2 * n_muscles, dtype=DTYPE))
        self.register_buffer("input_transform", torch.eye(2 * n_muscles, dtype=DTYPE))
        self.register_buffer("output_centre", torch.zeros(n_joints, dtype=DTYPE))
        self.register_buffer("output_scale", torch.ones(n_joints, dtype=DTYPE))
        self.set_normalisation(normalisation)

    # ---------------------------------------------------------------- what a type defines
    def build_layers(self) -> None:
        """Create the type's layers (float64)."""
        raise NotImplementedError

    def forward_normalised(self, z: torch.Tensor) -> torch.Tensor:
        """Normalised output y (..., n_joints) from normalised input z (..., 2 n_muscles)."""
        raise NotImplementedError

    def initialise(self, generator: torch.Generator) -> None:
        """Random initial weights drawn from ``generator``; the tension inputs' weights zero."""
        raise NotImplementedError

    def to_numpy(self) -> NumpyNetwork:
        """A NumPy snapshot with the normalisation folded into the weights (for control)."""
        raise NotImplementedError

    # ---------------------------------------------------------------- shared
    def same_type(self) -> GroupNetwork:
        """An untrained network of this type and size (its weights to be loaded)."""
        return type(self)(self.n_muscles, self.n_joints, self.hidden_size)

    def set_normalisation(self, norm: Normalisation) -> None:
        """Replace the stored normalisation (shapes must match)."""
        for name, value in (
            ("input_mean", norm.input_mean),
            ("input_transform", norm.input_transform),
            ("output_centre", norm.output_centre),
            ("output_scale", norm.output_scale),
        ):
            buf = getattr(self, name)
            value = torch.as_tensor(np.asarray(value), dtype=DTYPE)
            if value.shape != buf.shape:
                raise InvalidInputError(
                    f"Normalisation {name} has shape {tuple(value.shape)}; the network needs "
                    f"{tuple(buf.shape)}."
                )
            buf.copy_(value)

    @property
    def normalisation(self) -> Normalisation:
        """The stored normalisation as NumPy arrays."""
        return Normalisation(
            self.input_mean.detach().numpy().copy(),
            self.input_transform.detach().numpy().copy(),
            self.output_centre.detach().numpy().copy(),
            self.output_scale.detach().numpy().copy(),
        )

    def drop_tension_input(self) -> None:
        """Make the network a function of the lengths alone: its tension inputs stay at their
        normalised value 0 (the training mean) whatever the tensions are. The ablation of a
        length-only body image l → θ (docs/architecture.md, "Sweeps")."""
        with torch.no_grad():
            self.input_transform[self.n_muscles :, :] = 0.0

    @property
    def uses_tension(self) -> bool:
        """Whether the tensions reach the network (False after :meth:`drop_tension_input`)."""
        return bool(torch.any(self.input_transform[self.n_muscles :, :] != 0.0))

    def normalise(self, lengths: torch.Tensor, tensions: torch.Tensor) -> torch.Tensor:
        """Normalised input z, shape (N, 2 n_muscles)."""
        x = torch.cat([lengths, tensions], dim=-1)
        return (x - self.input_mean) @ self.input_transform.T

    def forward(self, lengths: torch.Tensor, tensions: torch.Tensor) -> torch.Tensor:
        """Joint angles (rad), shape (..., n_joints), from lengths (m) and tensions (N)."""
        y = self.forward_normalised(self.normalise(lengths, tensions))
        return self.output_centre + self.output_scale * y

    def _folded(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """The layers' weights (out, in) and biases in NumPy, with the input normalisation folded
        into the first layer and the output de-normalisation into the last."""
        layers = [m for m in self.children() if isinstance(m, torch.nn.Linear)]
        ws = [m.weight.detach().numpy().copy() for m in layers]
        bs = [m.bias.detach().numpy().copy() for m in layers]
        ws[0] = ws[0] @ self.input_transform.detach().numpy()
        bs[0] = bs[0] - ws[0] @ self.input_mean.detach().numpy()
        scale = self.output_scale.detach().numpy()
        ws[-1] = scale[:, None] * ws[-1]
        bs[-1] = self.output_centre.detach().numpy() + scale * bs[-1]
        return ws, bs


def _uniform(shape: tuple[int, ...], bound: float, generator: torch.Generator) -> torch.Tensor:
    return (torch.rand(*shape, generator=generator, dtype=DTYPE) * 2 - 1) * bound


class OneHiddenLayer(GroupNetwork):
    """The paper's network: one hidden layer (tanh), :func:`one_hidden_layer`."""

    kind = "one-hidden-layer"
    description = "the paper's network: one hidden layer of 64 tanh units"

    def build_layers(self) -> None:
        self.hidden = torch.nn.Linear(2 * self.n_muscles, self.hidden_size, dtype=DTYPE)
        self.output = torch.nn.Linear(self.hidden_size, self.n_joints, dtype=DTYPE)

    def forward_normalised(self, z: torch.Tensor) -> torch.Tensor:
        return one_hidden_layer(
            z, self.hidden.weight.T, self.hidden.bias, self.output.weight.T, self.output.bias
        )

    def initialise(self, generator: torch.Generator) -> None:
        n, h = self.n_muscles, self.hidden_size
        with torch.no_grad():
            # Bit for bit the draws of earlier versions: the bound, then the 1.7.
            self.hidden.weight.copy_(_uniform((h, 2 * n), 1.0 / np.sqrt(n), generator) * 1.7)
            self.hidden.weight[:, n:] = 0.0
            self.hidden.bias.copy_(_uniform((h,), 1.0, generator))
            self.output.weight.copy_(_uniform((self.n_joints, h), 1.0 / np.sqrt(h), generator))
            self.output.bias.zero_()

    def to_numpy(self) -> NumpyGroupNetwork:
        (w1, w2), (b1, b2) = self._folded()
        return NumpyGroupNetwork(w1, b1, w2, b2, self.n_muscles)


class TwoHiddenLayers(GroupNetwork):
    """Two hidden layers (tanh) of ``hidden`` units each: y = W3 tanh(W2 tanh(W1 z + b1) + b2)
    + b3. Trained online through autograd (no stacked fast path)."""

    kind = "two-hidden-layers"
    description = "two hidden layers of 32 tanh units"
    #: 32 × 32: about the paper's network's number of weights (1,600 against 1,200 for an arm).
    default_hidden = 32

    def build_layers(self) -> None:
        self.hidden = torch.nn.Linear(2 * self.n_muscles, self.hidden_size, dtype=DTYPE)
        self.hidden2 = torch.nn.Linear(self.hidden_size, self.hidden_size, dtype=DTYPE)
        self.output = torch.nn.Linear(self.hidden_size, self.n_joints, dtype=DTYPE)

    def forward_normalised(self, z: torch.Tensor) -> torch.Tensor:
        h1 = torch.tanh(self.hidden(z))
        return self.output(torch.tanh(self.hidden2(h1)))

    def initialise(self, generator: torch.Generator) -> None:
        n, h = self.n_muscles, self.hidden_size
        with torch.no_grad():
            self.hidden.weight.copy_(_uniform((h, 2 * n), 1.0 / np.sqrt(n), generator) * 1.7)
            self.hidden.weight[:, n:] = 0.0
            self.hidden.bias.copy_(_uniform((h,), 1.0, generator))
            self.hidden2.weight.copy_(_uniform((h, h), 1.7 / np.sqrt(h), generator))
            self.hidden2.bias.copy_(_uniform((h,), 0.5, generator))
            self.output.weight.copy_(_uniform((self.n_joints, h), 1.0 / np.sqrt(h), generator))
            self.output.bias.zero_()

    def to_numpy(self) -> NumpyTwoHiddenLayers:
        (w1, w2, w3), (b1, b2, b3) = self._folded()
        return NumpyTwoHiddenLayers(w1, b1, w2, b2, w3, b3, self.n_muscles)


#: The paper's network, what a body image is unless told otherwise.
DEFAULT_NETWORK = OneHiddenLayer.kind

#: Every group-network type by name.
NETWORK_TYPES: dict[str, type[GroupNetwork]] = {
    t.kind: t for t in (OneHiddenLayer, TwoHiddenLayers)
}


def network_type(kind: str) -> type[GroupNetwork]:
    """The group-network type called ``kind`` (:data:`NETWORK_TYPES`)."""
    if kind not in NETWORK_TYPES:
        raise UnknownNameError("network type", kind, NETWORK_TYPES)
    return NETWORK_TYPES[kind]


class NumpyNetwork(Protocol):
    """What control needs of a group network: θ(l, t) and ∂θ/∂l in NumPy, one sample fast."""

    n_muscles: int

    def angles(self, lengths: np.ndarray, tensions: np.ndarray) -> np.ndarray:
        """Joint angles (rad), shape (..., n_joints), from lengths (m) and tensions (N)."""
        ...

    def angles_and_jacobian(
        self, lengths: np.ndarray, tensions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (n_joints,) in rad and ∂θ/∂l (n_joints, n_muscles) in rad/m."""
        ...

    def tension_offset(self, tensions: np.ndarray) -> np.ndarray:
        """The first layer's pre-activation's tension part plus bias: fixed while t is."""
        ...

    def angles_and_jacobian_at(
        self, lengths: np.ndarray, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`angles_and_jacobian` with the tension part given by
        :meth:`tension_offset`."""
        ...


class _SplitFirstLayer:
    """What the NumPy snapshots share: the first layer's weights ``w1`` (hidden, 2 n_muscles)
    split into contiguous length and tension blocks (small matmuls on views are slower), the
    tension part of its pre-activation, and the Jacobian for given tensions."""

    w1: np.ndarray
    b1: np.ndarray
    n_muscles: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "_w1l", np.ascontiguousarray(self.w1[:, : self.n_muscles]))
        object.__setattr__(self, "_w1t", np.ascontiguousarray(self.w1[:, self.n_muscles :]))

    def angles_and_jacobian(
        self, lengths: np.ndarray, tensions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (n_joints,) in rad and ∂θ/∂l (n_joints, n_muscles) in rad/m, one sample."""
        return self.angles_and_jacobian_at(lengths, self.tension_offset(tensions))

    def tension_offset(self, tensions: np.ndarray) -> np.ndarray:
        """The first layer's pre-activation's tension part plus bias, (hidden,): fixed while t
        is."""
        return self._w1t @ tensions + self.b1

    def angles_and_jacobian_at(
        self, lengths: np.ndarray, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


@dataclass(frozen=True)
class NumpyGroupNetwork(_SplitFirstLayer):
    """θ = W2 tanh(W1 [l, t] + b1) + b2: :func:`one_hidden_layer` with the normalisation folded
    into the weights, in NumPy, for fast single evaluations in control (a
    :class:`NumpyNetwork`).

    Attributes:
        w1: (hidden, 2 n_muscles); b1: (hidden,); w2: (n_joints, hidden); b2: (n_joints,).
        n_muscles: muscles in the group.
    """

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    n_muscles: int

    def angles(self, lengths: np.ndarray, tensions: np.ndarray) -> np.ndarray:
        """Joint angles (rad), shape (..., n_joints), from lengths (m) and tensions (N)."""
        x = np.concatenate([lengths, tensions], axis=-1)
        return np.tanh(x @ self.w1.T + self.b1) @ self.w2.T + self.b2

    def angles_and_jacobian_at(
        self, lengths: np.ndarray, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`angles_and_jacobian` with the tension part given by :meth:`tension_offset`."""
        h = np.tanh(self._w1l @ lengths + offset)
        return self.w2 @ h + self.b2, (self.w2 * (1.0 - h * h)) @ self._w1l


@dataclass(frozen=True)
class NumpyTwoHiddenLayers(_SplitFirstLayer):
    """θ = W3 tanh(W2 tanh(W1 [l, t] + b1) + b2) + b3: :class:`TwoHiddenLayers` with the
    normalisation folded in, in NumPy (a :class:`NumpyNetwork`).

    Attributes:
        w1: (hidden, 2 n_muscles); b1: (hidden,); w2: (hidden, hidden); b2: (hidden,);
        w3: (n_joints, hidden); b3: (n_joints,).
        n_muscles: muscles in the group.
    """

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    w3: np.ndarray
    b3: np.ndarray
    n_muscles: int

    def angles(self, lengths: np.ndarray, tensions: np.ndarray) -> np.ndarray:
        """Joint angles (rad), shape (..., n_joints), from lengths (m) and tensions (N)."""
        x = np.concatenate([lengths, tensions], axis=-1)
        h1 = np.tanh(x @ self.w1.T + self.b1)
        return np.tanh(h1 @ self.w2.T + self.b2) @ self.w3.T + self.b3

    def angles_and_jacobian_at(
        self, lengths: np.ndarray, offset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        h1 = np.tanh(self._w1l @ lengths + offset)
        h2 = np.tanh(self.w2 @ h1 + self.b2)
        inner = (self.w2 * (1.0 - h1 * h1)) @ self._w1l
        return self.w3 @ h2 + self.b3, (self.w3 * (1.0 - h2 * h2)) @ inner
