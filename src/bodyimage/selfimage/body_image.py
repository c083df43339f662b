"""BodyImage: one network per muscle group, batched evaluation, Jacobians, and atomic save/load.

Files: ``body_image.pt`` (a plain state dict: ``{group}.{parameter}``) and ``body_image.json``
(format version, groups with joint and muscle names, joint limits, normalisation, network type
and hidden size, a
fingerprint of the geometric robot model, the servo offsets and the SHA-256 of the ``.pt``
bytes). Each file is written atomically; the JSON goes last and names the weights it belongs
to, so a save that stops between the two is detected on load.
"""

from __future__ import annotations

import hashlib
import io
import json
import numbers
import pickle
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bodyimage.exceptions import BodyImageMismatchError, InvalidInputError, UnknownNameError
from bodyimage.formats import excerpt
from bodyimage.io import (
    MAX_WEIGHTS_BYTES,
    atomic_write_bytes,
    read_json,
    read_limited,
    reading_error,
)
from bodyimage.robot.model import MuscleGroup, RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage.network import (
    DEFAULT_NETWORK,
    DTYPE,
    NETWORK_TYPES,
    GroupNetwork,
    Normalisation,
    NumpyNetwork,
    network_type,
)

FORMAT = "bodyimage.body_image"
VERSION = 1
WEIGHTS_FILE = "body_image.pt"
METADATA_FILE = "body_image.json"


def robot_fingerprint(robot: RobotModel) -> dict[str, Any]:
    """What a body image depends on: names, joint limits and geometric lengths.

    The hash covers joint and muscle names, joint ranges and the geometric muscle lengths (rounded
    to 1 µm) at the keyframes and at eight fixed postures, so a scene that includes the robot
    has the same fingerprint as the robot file, and any change that moves a muscle does not.

    Returns:
        ``{"hash": hex, "lengths_initial": {muscle: m}}``.
    """
    geo = GeometricMuscleModel(robot)
    lim = robot.joint_limits()
    probes = [robot.keyframe(k) for k in sorted(robot.keyframe_names)]
    probes += list(np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (8, len(lim))))
    lengths = geo.lengths(np.array(probes))
    content = {
        "joints": list(robot.joint_names),
        "muscles": list(robot.muscle_names),
        "ranges_urad": np.round(lim * 1e6).astype(np.int64).tolist(),
        "lengths_um": np.round(lengths * 1e6).astype(np.int64).tolist(),
    }
    digest = hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()
    initial = geo.lengths(robot.keyframe("initial"))
    return {
        "hash": digest,
        "lengths_initial": dict(zip(robot.muscle_names, initial.tolist(), strict=True)),
    }


class BodyImage:
    """The self-body image: one :class:`GroupNetwork` per muscle group of the robot.

    Args:
        robot: the nominal robot (names, groups, limits).
        networks: ``{group name: network}`` for every group of ``robot.groups``.
        info: free JSON-ready provenance (for example the pretraining report).
        servo_offsets: ``{servo joint: rad}`` added to the servo commands (Kengoro: the forearm
            and wrist joints), held as the array ``servo_offsets`` in ``servo_joints`` order (the
            robot's servo joints, arm after arm); missing joints 0.
    """

    def __init__(
        self,
        robot: RobotModel,
        networks: dict[str, GroupNetwork],
        info: dict[str, Any] | None = None,
        servo_offsets: dict[str, float] | None = None,
    ):
        missing = sorted(set(robot.groups) - set(networks))
        extra = sorted(set(networks) - set(robot.groups))
        if missing or extra:
            raise InvalidInputError(
                f"A body image needs one network per group {sorted(robot.groups)}; missing "
                f"{missing}, unknown {extra}."
            )
        for name, net in networks.items():
            g = robot.groups[name]
            if (net.n_muscles, net.n_joints) != (len(g.muscles), len(g.joints)):
                raise InvalidInputError(
                    f"Network of group {name!r} maps {net.n_muscles} muscles to {net.n_joints} "
                    f"joints; the group has {len(g.muscles)} and {len(g.joints)}."
                )
        self.robot = robot
        self.networks = {name: networks[name] for name in robot.groups}
        self.info = dict(info or {})
        self.servo_joints = robot.servo_joint_names
        self.servo_offsets = np.zeros(len(self.servo_joints))
        for name in servo_offsets or {}:
            if name not in self.servo_joints:
                raise UnknownNameError("servo joint", name, self.servo_joints)
        problems = servo_offset_problems(robot, servo_offsets or {})
        if problems:
            raise InvalidInputError(f"Servo offsets refused: {'; '.join(problems)}.")
        for name, value in (servo_offsets or {}).items():
            self.servo_offsets[self.servo_joints.index(name)] = float(value)
        self._muscle_index = {n: robot.muscle_index(g.muscles) for n, g in robot.groups.items()}
        self._qpos_index = {n: robot.qpos_index(g.joints) for n, g in robot.groups.items()}
        self._revision = 0
        self._numpy: tuple[int, dict[str, NumpyNetwork]] | None = None
        self._fingerprint: dict[str, Any] | None = None

    # ------------------------------------------------------------------------------ building
    @classmethod
    def untrained(
        cls,
        robot: RobotModel,
        hidden: int | Mapping[str, int] = 64,
        normalisations: dict[str, Normalisation] | None = None,
        seed: int = 0,
        network: str = DEFAULT_NETWORK,
    ) -> BodyImage:
        """Randomly initialised networks of type ``network`` (tension weights zero), seeded;
        ``hidden``: the hidden units of every group, or of each group by name."""
        kind = network_type(network)
        gen = torch.Generator().manual_seed(seed)
        nets = {}
        for name, g in robot.groups.items():
            norm = None if normalisations is None else normalisations[name]
            units = hidden if isinstance(hidden, int) else hidden[name]
            nets[name] = kind(len(g.muscles), len(g.joints), units, norm)
            nets[name].initialise(gen)
        return cls(robot, nets)

    @property
    def groups(self) -> dict[str, MuscleGroup]:
        """The robot's muscle groups, in order."""
        return self.robot.groups

    def muscle_index(self, group: str) -> np.ndarray:
        """Indices of a group's muscles in the robot's tendon order."""
        return self._muscle_index[group]

    def qpos_index(self, group: str) -> np.ndarray:
        """qpos indices of a group's joints."""
        return self._qpos_index[group]

    def mark_changed(self) -> None:
        """Call after changing network weights in place (invalidates the NumPy snapshot)."""
        self._revision += 1

    # ------------------------------------------------------------------------------ evaluation
    def group_angles(self, group: str, lengths: np.ndarray, tensions: np.ndarray) -> np.ndarray:
        """One group's joint angles (rad) from its lengths (m) and tensions (N), batched."""
        net = self.networks[group]
        with torch.no_grad():
            out = net(torch.as_tensor(lengths, dtype=DTYPE), torch.as_tensor(tensions, dtype=DTYPE))
        return out.numpy()

    def joint_angles(self, lengths: np.ndarray, tensions: np.ndarray) -> dict[str, np.ndarray]:
        """Joint angles of every group from all muscles' lengths and tensions.

        Args:
            lengths: muscle lengths in tendon order, (n_muscles,) or (N, n_muscles), m.
            tensions: muscle tensions, same shape, N.

        Returns:
            ``{group: angles}``, each (n_joints,) or (N, n_joints), rad, in the group's joint order.
        """
        lengths, tensions = self._check_inputs(lengths, tensions)
        return {
            name: self.group_angles(name, lengths[..., idx], tensions[..., idx])
            for name, idx in self._muscle_index.items()
        }

    def joint_angles_qpos(
        self, lengths: np.ndarray, tensions: np.ndarray, base: np.ndarray | str = "initial"
    ) -> np.ndarray:
        """Joint angles as a qpos: learned joints from the networks, the rest from ``base``."""
        angles = self.joint_angles(lengths, tensions)
        base_q = self.robot.keyframe(base) if isinstance(base, str) else np.asarray(base, float)
        shape = np.shape(lengths)[:-1] + (self.robot.model.nq,)
        q = np.broadcast_to(base_q, shape).copy()
        for name, a in angles.items():
            q[..., self._qpos_index[name]] = a
        return q

    def jacobian(self, group: str, lengths: np.ndarray, tensions: np.ndarray) -> np.ndarray:
        """∂θ/∂l of one group, (N, n_joints, n_muscles) in rad/m, by torch.func (batched)."""
        net = self.networks[group]
        lengths = torch.as_tensor(np.atleast_2d(lengths), dtype=DTYPE)
        tensions = torch.as_tensor(np.atleast_2d(tensions), dtype=DTYPE)
        jac = torch.func.vmap(torch.func.jacrev(net, argnums=0))(lengths, tensions)
        return jac.detach().numpy()

    def numpy_networks(self) -> dict[str, NumpyNetwork]:
        """NumPy snapshots of the networks for the control path (refreshed after changes)."""
        if self._numpy is None or self._numpy[0] != self._revision:
            self._numpy = (self._revision, {n: net.to_numpy() for n, net in self.networks.items()})
        return self._numpy[1]

    def _check_inputs(
        self, lengths: np.ndarray, tensions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        lengths = np.asarray(lengths, dtype=float)
        tensions = np.asarray(tensions, dtype=float)
        n = self.robot.model.ntendon
        if lengths.shape[-1:] != (n,) or tensions.shape != lengths.shape:
            raise InvalidInputError(
                f"Lengths and tensions must both have shape (..., {n}) in tendon order; got "
                f"{lengths.shape} and {tensions.shape}."
            )
        return lengths, tensions

    # ------------------------------------------------------------------------------ files
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Plain state dict ``{group}.{parameter or buffer}``."""
        return {
            f"{g}.{k}": v.detach().clone()
            for g, net in self.networks.items()
            for k, v in net.state_dict().items()
        }

    def fingerprint(self) -> dict[str, Any]:
        """The robot fingerprint (cached; see :func:`robot_fingerprint`)."""
        if self._fingerprint is None:
            self._fingerprint = robot_fingerprint(self.robot)
        return self._fingerprint

    def metadata(self, weights_sha256: str) -> dict[str, Any]:
        """The JSON metadata written beside the weights."""
        fp = self.fingerprint()
        groups = {}
        for name, g in self.groups.items():
            net = self.networks[name]
            groups[name] = {
                "joints": list(g.joints),
                "muscles": list(g.muscles),
                "joint_limits": self.robot.joint_limits(g.joints).tolist(),
                "network": net.kind,
                "hidden": net.hidden_size,
                "normalisation": net.normalisation.as_dict(),
                "geometric_lengths_initial": [fp["lengths_initial"][m] for m in g.muscles],
            }
        return {
            "format": FORMAT,
            "version": VERSION,
            "robot_hash": fp["hash"],
            "weights_file": WEIGHTS_FILE,
            "weights_sha256": weights_sha256,
            "groups": groups,
            "servo_offsets": dict(zip(self.servo_joints, self.servo_offsets.tolist(), strict=True)),
            "info": self.info,
        }

    def save(self, directory: str | Path) -> tuple[Path, Path]:
        """Write ``body_image.pt`` and ``body_image.json`` into ``directory``, atomically each.

        Returns:
            (weights path, metadata path).
        """
        directory = Path(directory)
        buf = io.BytesIO()
        torch.save(self.state_dict(), buf)
        payload = buf.getvalue()
        meta = self.metadata(hashlib.sha256(payload).hexdigest())
        # Serialise both before touching either file: a save that fails here changes nothing.
        text = (json.dumps(meta, indent=2, allow_nan=False) + "\n").encode()
        pt = atomic_write_bytes(directory / WEIGHTS_FILE, payload)
        js = atomic_write_bytes(directory / METADATA_FILE, text)
        return pt, js

    @classmethod
    def load(cls, directory: str | Path, robot: RobotModel) -> BodyImage:
        """Load a saved body image and check it against ``robot``.

        Args:
            directory: the folder holding ``body_image.pt`` and ``body_image.json`` (or the path
                of either file).
            robot: the nominal robot the body image must belong to.

        Raises:
            BodyImageMismatchError: listing every difference found.
            InvalidInputError: a file is missing, unreadable or larger than any body image's
                (``io.MAX_JSON_BYTES``, ``io.MAX_WEIGHTS_BYTES``), or its numbers cannot be used
                (non-finite weights, non-finite or zero normalisation constants, servo offsets
                that are not finite or exceed their joint's range), listing every problem.
        """
        directory = Path(directory)
        if directory.suffix in (".pt", ".json"):
            directory = directory.parent
        pt, js = directory / WEIGHTS_FILE, directory / METADATA_FILE
        for p in (pt, js):
            if not p.is_file():
                raise InvalidInputError(
                    f"Body image file {p} not found; `bodyimage learn -o FOLDER` writes a body "
                    "image into FOLDER."
                )
        meta = _read_metadata(js)
        try:
            payload = read_limited(pt, "Body image weights", MAX_WEIGHTS_BYTES)
        except OSError as exc:
            raise reading_error(exc, "Body image weights", pt) from exc
        diffs = _metadata_differences(meta, payload, robot)
        if diffs:  # what the metadata says against the robot (and the weights' checksum)
            raise BodyImageMismatchError(str(js), diffs)
        state = load_tensors(payload, pt)
        problems = _weights_problems(state, meta, robot)
        if problems:
            raise InvalidInputError(
                f"Body image weights {pt} do not fit the networks {METADATA_FILE} describes: "
                f"{'; '.join(problems)}."
            )
        nets = {}
        for name, g in robot.groups.items():
            gm = meta["groups"][name]
            net = _saved_type(gm)(len(g.muscles), len(g.joints), int(gm["hidden"]))
            prefix = f"{name}."
            sub = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
            try:
                net.load_state_dict(sub)
            except RuntimeError as exc:
                raise BodyImageMismatchError(
                    str(pt), [f"weights of group {name!r} do not fit its network: {exc}"]
                ) from exc
            nets[name] = net
        problems = _content_problems(meta, nets, robot)
        if problems:
            raise InvalidInputError(
                f"Body image {directory} cannot be used: {'; '.join(problems)}. Make it again "
                "(pretrain, or learn from a good one)."
            )
        return cls(robot, nets, info=meta.get("info"), servo_offsets=meta.get("servo_offsets"))

    def length_only(self) -> BodyImage:
        """A copy whose networks see the muscle lengths only (l → θ, the tensions ignored):
        :meth:`GroupNetwork.drop_tension_input` on every group."""
        out = self.copy()
        for net in out.networks.values():
            net.drop_tension_input()
        out.info["inputs"] = "length"
        out.mark_changed()
        return out

    def copy(self) -> BodyImage:
        """An independent deep copy (same robot)."""
        nets = {}
        for name, net in self.networks.items():
            new = net.same_type()
            new.load_state_dict(net.state_dict())
            nets[name] = new
        out = BodyImage(self.robot, nets, info=json.loads(json.dumps(self.info)))
        out.servo_offsets = self.servo_offsets.copy()
        out._fingerprint = self._fingerprint
        return out


def _saved_type(group_meta: dict[str, Any]) -> type[GroupNetwork]:
    """The network type a group's metadata names (files before types were named: the paper's)."""
    return network_type(group_meta.get("network", DEFAULT_NETWORK))


def _group_differences(
    name: str, g: MuscleGroup, gm: dict[str, Any], fp: dict[str, Any], robot: RobotModel
) -> tuple[list[str], bool]:
    """How one group's saved metadata differs from the robot's group; and whether a difference
    was found that says what changed (names, ranges, lengths), beyond the fingerprint."""
    diffs: list[str] = []
    specific = False
    saved_kind = gm.get("network", DEFAULT_NETWORK)
    if not (isinstance(saved_kind, str) and saved_kind in NETWORK_TYPES):
        diffs.append(
            f"group {name!r} is a network of type {str(saved_kind)[:40]!r}, which this "
            f"version does not know (it knows {', '.join(NETWORK_TYPES)})"
        )
    for kind, have, want in (
        ("joints", gm.get("joints"), list(g.joints)),
        ("muscles", gm.get("muscles"), list(g.muscles)),
    ):
        if have != want:
            only_file = [x for x in have or [] if x not in want]
            only_robot = [x for x in want if x not in (have or [])]
            detail = (
                f"only in file {excerpt(only_file)}, only in robot {only_robot}"
                if only_file or only_robot
                else f"same names in another order: file {excerpt(have, 400)}, robot {want}"
            )
            diffs.append(f"group {name!r} {kind} differ: {detail}")
            specific = True
    if gm.get("joints") == list(g.joints):
        saved = np.asarray(gm.get("joint_limits"), dtype=float)
        now = robot.joint_limits(g.joints)
        if saved.shape != now.shape:
            diffs.append(
                f"group {name!r} has {len(saved)} joint ranges in the file, {len(now)} joints"
            )
            specific = True
        elif not np.allclose(saved, now, atol=1e-9):
            for j, a, b in zip(g.joints, saved.tolist(), now.tolist(), strict=False):
                if not np.allclose(a, b, atol=1e-9):
                    diffs.append(
                        f"joint range of {j!r} differs: file [{np.degrees(a[0]):.2f}°, "
                        f"{np.degrees(a[1]):.2f}°], robot [{np.degrees(b[0]):.2f}°, "
                        f"{np.degrees(b[1]):.2f}°]"
                    )
            specific = True
    if gm.get("muscles") == list(g.muscles):
        saved = np.asarray(gm.get("geometric_lengths_initial"), dtype=float)
        now = np.array([fp["lengths_initial"][m] for m in g.muscles])
        if saved.shape != now.shape:
            diffs.append(
                f"group {name!r} has {len(saved)} geometric lengths in the file, {len(now)} muscles"
            )
            specific = True
        else:
            off = np.abs(saved - now)
            bad = [
                f"{m} ({d * 1e3:.3f} mm)" for m, d in zip(g.muscles, off, strict=True) if d > 1e-6
            ]
            if bad:
                diffs.append(
                    f"geometric lengths at keyframe 'initial' differ in group {name!r}: "
                    + ", ".join(bad)
                )
                specific = True
    return diffs, specific


def _metadata_differences(meta: dict[str, Any], payload: bytes, robot: RobotModel) -> list[str]:
    """Every way the saved metadata and weights differ from what ``robot`` needs."""
    diffs: list[str] = []
    if meta.get("format") != FORMAT:
        return [f"format is {excerpt(meta.get('format'))}, expected {FORMAT!r}"]
    if meta.get("version") != VERSION:
        diffs.append(f"format version is {excerpt(meta.get('version'))}, this code reads {VERSION}")
    sha = hashlib.sha256(payload).hexdigest()
    if meta.get("weights_sha256") != sha:
        diffs.append(
            f"{WEIGHTS_FILE} (sha256 {sha[:12]}) is not the file the metadata describes "
            f"(sha256 {str(meta.get('weights_sha256'))[:12]}); the two were not saved together"
        )
    groups = meta.get("groups", {})
    if set(groups) != set(robot.groups):
        diffs.append(f"groups are {excerpt(sorted(groups))}, the robot has {sorted(robot.groups)}")
    fp = robot_fingerprint(robot)
    specific = False
    for name in sorted(set(groups) & set(robot.groups)):
        found, said = _group_differences(name, robot.groups[name], groups[name], fp, robot)
        diffs += found
        specific = specific or said
    if meta.get("robot_hash") != fp["hash"] and not specific:
        diffs.append(
            f"robot model fingerprint differs (file {str(meta.get('robot_hash'))[:12]}, robot "
            f"{fp['hash'][:12]}): names, limits and lengths at 'initial' agree, so the muscle "
            "geometry differs at other postures (or the keyframes differ)"
        )
    return diffs


#: At most this many names are quoted per kind of problem; the rest are counted.
_SHOWN = 3


def _listed(items: list[str]) -> str:
    """``items`` joined, the first :data:`_SHOWN` of them and how many more."""
    shown = ", ".join(items[:_SHOWN])
    return shown + (f" and {len(items) - _SHOWN} more" if len(items) > _SHOWN else "")


def _kinds(*kinds: tuple[str, list[str]]) -> list[str]:
    """One line per kind of problem that has items: its text and the items :func:`_listed`."""
    return [f"{text} {_listed(items)}" for text, items in kinds if items]


def _non_finite(values: np.ndarray) -> str:
    """What is not finite in ``values`` ("2 NaN, 1 inf"), empty if all is finite."""
    nan = int(np.isnan(values).sum())
    inf = int(np.isinf(values).sum())
    return ", ".join(f"{n} {kind}" for n, kind in ((nan, "NaN"), (inf, "inf")) if n)


def servo_offset_problems(robot: RobotModel, offsets: Any, where: str = "") -> list[str]:
    """What is wrong with ``{servo joint: rad}`` offsets, one line per kind (empty if nothing).

    An offset must be a finite number no larger in magnitude than its joint's range width
    (high − low): a larger one puts every servo command at a joint limit, where the controller
    would clip it without a word. Names that are not servo joints are reported too. ``where``
    (for example ``" in body_image.json"``) follows "servo offsets" in each line.
    """
    if not isinstance(offsets, dict):
        return [
            f"servo offsets{where} must map joint names to radians, not a {type(offsets).__name__}"
        ]
    joints = robot.servo_joint_names
    unknown, not_number, not_finite, too_large = [], [], [], []
    for name, value in offsets.items():
        if name not in joints:
            unknown.append(repr(str(name)[:30]))
        elif isinstance(value, bool) or not isinstance(value, numbers.Real):
            not_number.append(f"{name!r} ({str(value)[:20]!r})")
        elif not np.isfinite(value):
            not_finite.append(f"{name!r} ({value})")
        else:
            lo, hi = robot.joint_limits([name])[0]
            if abs(value) > hi - lo:
                too_large.append(
                    f"{name!r} ({value:.4g} rad, range width {np.degrees(hi - lo):.1f}°)"
                )
    problems = _kinds(
        (f"servo offsets{where} not a number for", not_number),
        (f"servo offsets{where} not finite for", not_finite),
        (
            f"servo offsets{where} larger than the joint's range (every command at a limit) for",
            too_large,
        ),
    )
    if unknown:
        problems.insert(
            0,
            f"servo offsets{where} of unknown joints {_listed(unknown)} (the servo joints are "
            f"{_listed([repr(j) for j in joints])})",
        )
    return problems


def _content_problems(
    meta: dict[str, Any], nets: dict[str, GroupNetwork], robot: RobotModel
) -> list[str]:
    """Every number of a loaded body image that cannot be used, one line per kind: non-finite
    weights, non-finite or zero normalisation constants (those the loaded networks use, and
    those the metadata records), bad servo offsets."""
    weights, norms, zero_scale, meta_norms = [], [], [], []
    for name, net in nets.items():
        for found, tensors in ((weights, net.named_parameters()), (norms, net.named_buffers())):
            for key, tensor in tensors:
                bad = _non_finite(tensor.detach().numpy())
                if bad:
                    found.append(f"{name}.{key} ({bad})")
        scale = net.output_scale.detach().numpy()
        joints = robot.groups[name].joints
        zeros = [repr(j) for j, s in zip(joints, scale, strict=True) if s == 0]
        if zeros:
            zero_scale.append(f"{name}.output_scale for {_listed(zeros)}")
        saved = meta["groups"][name].get("normalisation")
        if not isinstance(saved, dict):
            if saved is not None:
                meta_norms.append(f"{name} (not a mapping)")
            continue
        for key in ("input_mean", "input_transform", "output_centre", "output_scale"):
            if key not in saved:
                continue
            try:
                values = np.asarray(saved[key], dtype=float)
            except (TypeError, ValueError, OverflowError):  # overflow: an integer beyond 1.8e308
                meta_norms.append(f"{name}.{key} (not numbers)")
                continue
            bad = _non_finite(values)
            if key == "output_scale" and np.any(values == 0):
                bad = ", ".join(x for x in (bad, f"{int(np.sum(values == 0))} zero") if x)
            if bad:
                meta_norms.append(f"{name}.{key} ({bad})")
    problems = _kinds(
        (f"non-finite weights in {WEIGHTS_FILE}:", weights),
        (f"non-finite normalisation in {WEIGHTS_FILE}:", norms),
        (f"zero output scale in {WEIGHTS_FILE}:", zero_scale),
        (f"non-finite or zero normalisation in {METADATA_FILE}:", meta_norms),
    )
    return problems + servo_offset_problems(
        robot, meta.get("servo_offsets") or {}, f" in {METADATA_FILE}"
    )


# ------------------------------------------------------------------------------ reading the files
#: The most hidden units a group network of a saved body image may have (pretraining gives 64):
#: a larger number in ``body_image.json`` is damage, refused before any network is built for it.
MAX_HIDDEN = 1 << 20


def _read_metadata(path: Path) -> dict[str, Any]:
    """``body_image.json`` parsed and its structure checked (:func:`_structure_problems`), or
    one line naming it and what is wrong: not UTF-8, not JSON, not an object, a field of the
    wrong type."""
    meta = read_json(path, "Body image metadata")
    if not isinstance(meta, dict):
        raise InvalidInputError(
            f"Body image metadata {path} holds {_json_type(meta)}, not an object: it is no "
            f"{METADATA_FILE} of a body image."
        )
    problems = _structure_problems(meta)
    if problems:
        more = f"; and {len(problems) - _SHOWN} more" if len(problems) > _SHOWN else ""
        raise InvalidInputError(
            f"Body image metadata {path} is damaged: {'; '.join(problems[:_SHOWN])}{more}."
        )
    return meta


def _json_type(value: Any) -> str:
    """How a message names a JSON value: its type, and a scalar's value by an excerpt."""
    if isinstance(value, dict | list):
        return "an object" if isinstance(value, dict) else "an array"
    if value is None:
        return "null"
    kind = {bool: "a boolean", str: "a string"}.get(type(value), "a number")
    return f"{kind} {excerpt(value, 40)}"


def _is_number(value: Any) -> bool:
    """Whether ``value`` is a JSON number a float holds (not a boolean, not an integer beyond
    1.8e308)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _are_names(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _are_ranges(value: Any) -> bool:
    return isinstance(value, list) and all(
        isinstance(r, list) and len(r) == 2 and all(_is_number(x) for x in r) for r in value
    )


def _are_numbers(value: Any) -> bool:
    return isinstance(value, list) and all(_is_number(x) for x in value)


def _is_hidden_size(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_HIDDEN


#: The fields of a group in ``body_image.json`` that loading reads: (key, check, what it holds).
_GROUP_FIELDS = (
    ("joints", _are_names, "an array of names"),
    ("muscles", _are_names, "an array of names"),
    ("joint_limits", _are_ranges, "an array of [low, high] numbers"),
    ("geometric_lengths_initial", _are_numbers, "an array of numbers"),
    ("hidden", _is_hidden_size, f"a whole number of hidden units from 1 to {MAX_HIDDEN:,}"),
)


def _structure_problems(meta: dict[str, Any]) -> list[str]:
    """Every field of the metadata that loading reads and that is missing or of the wrong type,
    one line each: the groups (an object of objects) and each group's :data:`_GROUP_FIELDS`,
    the info (an object). Empty for a file of another format (:func:`_metadata_differences`
    names it); the normalisation and the servo offsets are :func:`_content_problems`'."""
    if meta.get("format") != FORMAT:
        return []
    problems = []
    info = meta.get("info")
    if info is not None and not isinstance(info, dict):
        problems.append(f"info is {_json_type(info)}, not an object")
    groups = meta.get("groups", {})
    if not isinstance(groups, dict):
        return [*problems, f"groups is {_json_type(groups)}, not an object"]
    for name, group in groups.items():
        where = f"group {excerpt(name, 40)}"
        if not isinstance(group, dict):
            problems.append(f"{where} is {_json_type(group)}, not an object")
            continue
        for key, check, wanted in _GROUP_FIELDS:
            if key not in group:
                problems.append(f"{where} lacks {key!r}")
            elif not check(group[key]):
                problems.append(f"{where}: {key} is {_json_type(group[key])}, not {wanted}")
    return problems


def load_tensors(payload: bytes, path: str | Path) -> Any:
    """What ``torch.save`` wrote into ``payload`` (the bytes of the file ``path``), read with
    ``weights_only=True``: tensors and plain containers, nothing else is unpickled.

    Raises:
        InvalidInputError: one line naming the file: it is empty, it is not a complete PyTorch
            file (truncated, damaged), or it holds other objects (refused, without torch's
            advice to load it with that safety check off).
    """
    if not payload:
        raise InvalidInputError(f"{path} is empty (0 bytes): it holds no tensors.")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch's remarks on pickles it did not write
            return torch.load(io.BytesIO(payload), weights_only=True)
    except pickle.UnpicklingError:
        # torch's message advises weights_only=False, which runs whatever code the file holds.
        raise InvalidInputError(
            f"{path} holds objects other than tensors; refused (it may be unsafe to load)."
        ) from None
    except Exception as exc:  # noqa: BLE001 - torch fails in many ways on bytes it did not write
        raise InvalidInputError(
            f"{path} is truncated or damaged: its {len(payload):,} bytes are not a complete "
            "PyTorch file."
        ) from exc


def _weights_problems(state: Any, meta: dict[str, Any], robot: RobotModel) -> list[str]:
    """What keeps the tensors of ``body_image.pt`` from being the networks the metadata describes
    (one line per kind; empty if nothing): not a mapping of names to tensors, tensors missing, of
    no network, of another shape or not floating point. The networks' shapes are those of
    networks built on PyTorch's meta device: nothing is allocated for them."""
    if not isinstance(state, dict):
        return [f"they are a {type(state).__name__}, not tensors by name"]
    odd = [
        excerpt(k, 40) for k, v in state.items() if not (isinstance(k, str) and torch.is_tensor(v))
    ]
    if odd:
        return [f"entries that are not tensors by name: {_listed(odd)}"]
    expected: dict[str, tuple[int, ...]] = {}
    for name, g in robot.groups.items():
        with torch.device("meta"):
            kind = _saved_type(meta["groups"][name])
            net = kind(len(g.muscles), len(g.joints), meta["groups"][name]["hidden"])
        expected.update({f"{name}.{k}": tuple(v.shape) for k, v in net.state_dict().items()})
    missing, shapes, not_float = [], [], []
    for key, shape in expected.items():
        if key not in state:
            missing.append(key)
        elif tuple(state[key].shape) != shape:
            shapes.append(f"{key} {tuple(state[key].shape)}, not {shape}")
        elif not state[key].is_floating_point():
            not_float.append(f"{key} ({state[key].dtype})")
    unknown = [excerpt(k, 40) for k in state if k not in expected]
    return _kinds(
        ("missing tensors", missing),
        ("tensors of no network", unknown),
        ("tensors of another shape:", shapes),
        ("tensors not of floating point:", not_float),
    )
