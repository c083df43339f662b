"""The simulated robot's complete state, to checkpoint it and continue bit for bit.

A plant is more than MuJoCo's state: the muscle units carry motor targets, encoder offsets and
the wires' creep (``actuator.MuscleUnits``), the servos an integral, the hands their grip state,
the sensors a random generator, and the plant changes its own model as it runs (the muscle
units' linearisation and guide friction, the person's hold, the removed wheel). A snapshot holds
all of it, found generically so that state added later (a new joint, a new unit) is carried too:

- MuJoCo: ``mj_getState(mjSTATE_INTEGRATION)`` (time, qpos, qvel, act, warm start, controls,
  applied forces, ... everything ``mj_step`` depends on) and every numeric array of the model
  and its options.
- Python: every attribute of the plant and of the objects of ``bodyimage.sim`` it holds (muscle
  units, grips, hands), recursively: arrays that own their memory (views into MuJoCo's arrays
  are MuJoCo's state), numbers, strings, random generators, dicts and dataclasses of them.

Derived quantities (tendon lengths, sensor data, contacts) are recomputed by ``mj_forward`` on
both sides: :func:`capture` calls it before reading, :func:`restore` after writing, so the
original and the restored plant continue identically. A plant to restore into is built the same
way as the original (same seed, severity and wheel, the initial posture taken); a snapshot that
does not fit it (another robot, another version of the simulator) is refused with the
differences.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError

FORMAT = "bodyimage.plant_snapshot.v1"
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
#: Attributes never captured: the compiled model and data (captured through MuJoCo's API),
#: renderers (GPU resources) and what the plant derives once from its seed.
_SKIP = {"_model", "_data", "model", "_renderers", "robot", "_geometric", "_report", "params"}


def _is_sim_object(value: Any) -> bool:
    return type(value).__module__.startswith("bodyimage.sim.") and hasattr(value, "__dict__")


def _is_plain(value: Any) -> bool:
    return value is None or (
        isinstance(value, bool | int | float | str) and not isinstance(value, np.generic)
    )


def _walk(obj: Any, prefix: str, arrays: dict, python: dict) -> None:
    """Collect the state of ``obj``'s attributes under ``prefix``."""
    items = obj.items() if isinstance(obj, dict) else vars(obj).items()
    for name, value in items:
        if not isinstance(name, str) or name in _SKIP:
            continue
        key = f"{prefix}.{name}"
        if isinstance(value, np.ndarray):
            if value.flags.owndata or value.base is None:
                arrays[key] = value.copy()
        elif isinstance(value, np.random.Generator):
            python[key] = {"generator": value.bit_generator.state}
        elif isinstance(value, np.generic):
            python[key] = {"numpy": [value.dtype.str, value.item()]}
        elif _is_plain(value):
            python[key] = {"value": value}
        elif isinstance(value, tuple) and all(_is_plain(v) for v in value):
            python[key] = {"tuple": list(value)}
        elif isinstance(value, dict) and all(_is_plain(v) for v in value.values()):
            python[key] = {"plain_dict": [[k, v] for k, v in value.items()]}
        elif isinstance(value, dict):
            python[key] = {"dict": sorted(map(str, value))}
            _walk(value, key, arrays, python)
        elif dataclasses.is_dataclass(value) and not value.__dataclass_params__.frozen:
            python[key] = {"object": type(value).__qualname__}
            _walk(value, key, arrays, python)
        elif _is_sim_object(value):
            python[key] = {"object": type(value).__qualname__}
            _walk(value, key, arrays, python)
        # Anything else (frozen parameters, MuJoCo handles, functions) is fixed by the seed.


def _model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every numeric array of the model and of its options (views, to read or write)."""
    out = {}
    for owner, prefix in ((model, "model"), (model.opt, "model.opt")):
        for name in dir(owner):
            if name.startswith("_"):
                continue
            value = getattr(owner, name)
            if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
                out[f"{prefix}.{name}"] = value
    return out


def _model_scalars(model: mujoco.MjModel) -> dict[str, float | int]:
    opt = model.opt
    return {
        name: getattr(opt, name)
        for name in dir(opt)
        if not name.startswith("_") and isinstance(getattr(opt, name), int | float)
    }


def capture(plant) -> dict[str, np.ndarray]:
    """The plant's complete state as named arrays (``np.savez``-ready).

    Brings the plant's derived quantities up to date first (``mj_forward``; the state itself is
    unchanged), as :func:`restore` does after writing.
    """
    model, data = plant.physics
    mujoco.mj_forward(model, data)
    size = mujoco.mj_stateSize(model, STATE_SPEC)
    physics = np.empty(size)
    mujoco.mj_getState(model, data, physics, STATE_SPEC)
    arrays: dict[str, np.ndarray] = {"mujoco.state": physics}
    arrays.update({k: v.copy() for k, v in _model_arrays(model).items()})
    python: dict[str, Any] = {"model.opt": {"scalars": _model_scalars(model)}}
    _walk(plant, "plant", arrays, python)
    arrays["format"] = np.array(FORMAT)
    arrays["python"] = np.array(json.dumps(python, sort_keys=True))
    return arrays


def restore(plant, snapshot: dict[str, np.ndarray]) -> None:
    """Put ``plant`` (built like the captured one) into the captured state, in place.

    Raises:
        InvalidInputError: if the snapshot is not one or was taken of another kind of plant.
    """
    if str(snapshot.get("format", "")) != FORMAT:
        raise InvalidInputError(f"Not a plant snapshot ({FORMAT}).")
    model, data = plant.physics
    python_saved = json.loads(str(snapshot["python"]))
    arrays_now: dict[str, np.ndarray] = {}
    python_now: dict[str, Any] = {"model.opt": {"scalars": _model_scalars(model)}}
    _walk(plant, "plant", arrays_now, python_now)
    targets = {**_model_arrays(model), **arrays_now}
    saved_keys = set(snapshot) - {"format", "python", "mujoco.state"}
    problems = _differences(targets, saved_keys, snapshot, python_now, python_saved)
    size = mujoco.mj_stateSize(model, STATE_SPEC)
    if snapshot["mujoco.state"].shape != (size,):
        problems.append(f"MuJoCo state of {snapshot['mujoco.state'].size} numbers, not {size}")
    if problems:
        shown = "; ".join(problems[:6]) + ("; ..." if len(problems) > 6 else "")
        raise InvalidInputError(f"The plant snapshot does not fit this simulated robot: {shown}.")
    for name, value in python_saved["model.opt"]["scalars"].items():
        setattr(model.opt, name, value)
    for key, target in targets.items():
        if key.startswith("model"):
            target[...] = snapshot[key]
    mujoco.mj_setState(model, data, np.asarray(snapshot["mujoco.state"], float), STATE_SPEC)
    _assign(plant, "plant", snapshot, python_saved)
    mujoco.mj_forward(model, data)


def _differences(targets, saved_keys, snapshot, python_now, python_saved) -> list[str]:
    problems = []
    for key in sorted(set(targets) ^ saved_keys):
        problems.append(f"{key} {'only in the snapshot' if key in saved_keys else 'missing'}")
    for key in sorted(set(targets) & saved_keys):
        if snapshot[key].shape != targets[key].shape:
            problems.append(f"{key} has shape {snapshot[key].shape}, not {targets[key].shape}")
    kinds = {k: next(iter(v)) for k, v in python_now.items()}
    saved_kinds = {k: next(iter(v)) for k, v in python_saved.items()}
    for key in sorted(set(kinds) ^ set(saved_kinds)):
        problems.append(f"{key} {'only in the snapshot' if key in saved_kinds else 'missing'}")
    for key in sorted(set(kinds) & set(saved_kinds)):
        if kinds[key] != saved_kinds[key] or (
            kinds[key] in ("object", "dict") and python_now[key] != python_saved[key]
        ):
            problems.append(f"{key} is {python_now[key]}, not {python_saved[key]}")
    return problems


def _assign(obj: Any, prefix: str, arrays: dict, python: dict) -> None:
    """Write the captured values back into ``obj``'s attributes (arrays in place)."""
    items = list(obj.items() if isinstance(obj, dict) else vars(obj).items())
    for name, value in items:
        key = f"{prefix}.{name}"
        if key in arrays:
            value[...] = arrays[key]
            continue
        entry = python.get(key)
        if entry is None:
            continue
        if "generator" in entry:
            value.bit_generator.state = entry["generator"]
        elif "plain_dict" in entry:
            value.clear()
            value.update((k, v) for k, v in entry["plain_dict"])
        elif "object" in entry or "dict" in entry:
            _assign(value, key, arrays, python)
        else:
            if "numpy" in entry:
                new = np.dtype(entry["numpy"][0]).type(entry["numpy"][1])
            else:
                new = entry["value"] if "value" in entry else tuple(entry["tuple"])
            if isinstance(obj, dict):
                obj[name] = new
            else:
                setattr(obj, name, new)
