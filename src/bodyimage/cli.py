"""The ``bodyimage`` command."""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

from bodyimage.exceptions import BodyImageError

#: ``ctx.meta`` key of the ``--debug`` flag.
DEBUG_KEY = "bodyimage.debug"
_CLICK = {c.__name__: c for c in typer.BadParameter.__mro__}
#: What click and typer raise on purpose (usage errors, exits): they pass through the guard.
_CLI_CONTROL = (typer.Exit, typer.Abort, _CLICK["ClickException"])
_USAGE_ERROR = _CLICK["UsageError"]


def describe_error(exc: BaseException) -> str:
    """One line for a user: what was wrong and, for a file, which path (docs/architecture.md,
    "Files and failures")."""
    if isinstance(exc, BodyImageError):
        text = str(exc)
    elif isinstance(exc, OSError):
        paths = " -> ".join(str(p) for p in (exc.filename, exc.filename2) if p is not None)
        what = exc.strerror or str(exc) or type(exc).__name__
        text = f"{paths}: {what}" if paths else what
    elif isinstance(exc, MemoryError):
        text = "out of memory"
    else:
        text = (
            f"unexpected {type(exc).__name__}: {exc} (`bodyimage --debug ...` shows the traceback)"
        )
    return re.sub(r"\s*\n\s*", " ", text.strip())


def _usage_failure(exc) -> None:
    """A command line that does not parse: one line (``bodyimage`` alone still shows the help)."""
    if type(exc).__name__ == "NoArgsIsHelpError":
        raise exc
    where = exc.ctx.command_path if exc.ctx is not None else "bodyimage"
    fail(f"{exc.format_message()} (see `{where} --help`)")


class GuardedGroup(TyperGroup):
    """The command group: an error anywhere below it becomes one line on stderr and exit status
    2, never a traceback (``--debug`` or ``BODYIMAGE_DEBUG=1`` lets the traceback through)."""

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except _USAGE_ERROR as exc:
            _usage_failure(exc)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except _USAGE_ERROR as exc:
            _usage_failure(exc)
        except _CLI_CONTROL:
            raise
        except Exception as exc:
            if ctx.meta.get(DEBUG_KEY) or os.environ.get("BODYIMAGE_DEBUG") == "1":
                raise
            fail(describe_error(exc))


app = typer.Typer(
    cls=GuardedGroup,
    help="Toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
model_app = typer.Typer(
    help="Inspect and render the nominal robot model.", no_args_is_help=True, rich_markup_mode=None
)
app.add_typer(model_app, name="model")

console = Console(highlight=False)


def say(text: str) -> None:
    """Print a message as it is: brackets in it are text, not markup."""
    console.print(text, markup=False, highlight=False, soft_wrap=True)


def seed_option():
    """The ``--seed`` option: a simulated robot's deformation seed, a whole number ≥ 0."""
    return typer.Option(0, min=0, help="Which simulated robot (deformation seed, 0 or more).")


def _version(value: bool) -> None:
    if value:
        from bodyimage import __version__

        typer.echo(f"bodyimage {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    ctx: typer.Context,
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    debug: bool = typer.Option(
        False, "--debug", help="On an error, show the traceback instead of one line."
    ),
) -> None:
    """Toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex)."""
    ctx.meta[DEBUG_KEY] = debug


def severity_option():
    """The ``--severity`` option of the commands that build a simulated robot."""
    from bodyimage.sim.deform import DEFAULT_SEVERITY, MAX_SEVERITY

    return typer.Option(
        DEFAULT_SEVERITY,
        help=f"How wrong the simulated robot is against its geometric model: 0 = ideal, "
        f"{DEFAULT_SEVERITY:g} = the default robot (identified from the paper), at most "
        f"{MAX_SEVERITY:g}.",
    )


def fail(message: str) -> None:
    """Print an error (one line, on stderr, as plain text) and exit with status 2."""
    line = re.sub(r"\s*\n\s*", " ", str(message).strip())
    typer.echo(f"error: {line}", err=True)
    raise typer.Exit(code=2)


@model_app.command("info")
def model_info(
    model_path: Path | None = typer.Option(None, "--model", help="MJCF file (default: packaged)."),
) -> None:
    """Joints, muscles, groups and masses of the robot model, as tables."""
    from bodyimage.robot.model import RobotModel

    robot = RobotModel(model_path)
    m = robot.model
    joints = Table(title="Joints (angles in degrees)")
    for col in ("joint", "min (deg)", "max (deg)", "home (deg)", "initial (deg)", "drive"):
        joints.add_column(col)
    home, init = robot.keyframe("home"), robot.keyframe("initial")
    servo = {j for s in ("left", "right") for j in robot.servo_joints(s)}
    for name, (lo, hi), i in zip(
        robot.joint_names, robot.joint_limits(), robot.qpos_index(robot.joint_names), strict=True
    ):
        joints.add_row(
            name,
            f"{np.degrees(lo):.0f}",
            f"{np.degrees(hi):.0f}",
            f"{np.degrees(home[i]):.1f}",
            f"{np.degrees(init[i]):.1f}",
            "servo" if name in servo else "muscles",
        )
    console.print(joints)

    groups = Table(title="Muscle groups")
    for col in ("group", "joints", "muscles"):
        groups.add_column(col)
    for g in robot.groups.values():
        groups.add_row(g.name, "\n".join(g.joints), "\n".join(g.muscles))
    console.print(groups)

    bodies = Table(title=f"Bodies (total {robot.total_mass:.2f} kg)")
    for col in ("body", "mass (kg)", "inertia diag (kg m²)"):
        bodies.add_column(col)
    for b in range(1, m.nbody):
        bodies.add_row(
            robot.body_names[b],
            f"{m.body_mass[b]:.2f}",
            " ".join(f"{x:.2e}" for x in m.body_inertia[b]),
        )
    console.print(bodies)


@model_app.command("render")
def model_render(
    output: Path = typer.Option(Path("out/render"), "--output", "-o", help="Folder for the PNGs."),
    keyframe: str = typer.Option("initial", help="Keyframe to show (home or initial)."),
    width: int = typer.Option(640, min=64, max=4096, help="Image width in pixels."),
    height: int = typer.Option(480, min=48, max=4096, help="Image height in pixels."),
) -> None:
    """PNG images of the robot from the head camera and from an outside camera."""
    import mujoco

    from bodyimage.io import check_output_dir
    from bodyimage.report.render import render_camera, save_png
    from bodyimage.robot.model import RobotModel, default_scene_path

    robot = RobotModel(default_scene_path())
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.keyframe(keyframe)
    mujoco.mj_forward(robot.model, data)
    check_output_dir(output)
    for cam in ("head_camera", "outside"):
        img = render_camera(robot.model, data, cam, width, height)
        path = save_png(img, output / f"{keyframe}_{cam}.png")
        say(f"wrote {path}")


def _read_ik_targets(path: Path) -> list:
    """Parse a TARGETS.json file; errors name the target index and field."""
    from bodyimage.exceptions import InvalidInputError
    from bodyimage.io import read_json
    from bodyimage.posture.target import HandTarget

    payload = read_json(path, "targets file")
    if not isinstance(payload, dict) or not isinstance(payload.get("targets"), list):
        raise InvalidInputError(f"{path}: expected an object with a 'targets' list.")
    return [HandTarget.from_dict(t, i) for i, t in enumerate(payload["targets"])]


@app.command("ik")
def ik_command(
    input_path: Path = typer.Option(..., "--input", help="TARGETS.json (body frame, metres)."),
    output: Path = typer.Option(..., "--output", help="RESULT.json to write."),
    no_scapula: bool = typer.Option(False, "--no-scapula", help="Stop after the fixed-scapula IK."),
    rhythm_ratio: float = typer.Option(1.0 / 2.7, "--rhythm-ratio", help="Rhythm ratio A."),
    strict_rhythm: bool = typer.Option(
        False,
        "--strict-rhythm",
        help="Always apply the full rhythm, even where it leaves the target out of reach "
        "(default: apply the largest share that reaches it, reported as rhythm_scale).",
    ),
) -> None:
    """Hand-pose IK with the scapulohumeral rhythm for each target in a JSON file."""
    import time

    from bodyimage.io import atomic_write_json, check_output_file
    from bodyimage.posture.rhythm import RhythmIK

    check_output_file(output, input_path)
    targets = _read_ik_targets(input_path)
    rhythm = RhythmIK(_hand_ik(), ratio=rhythm_ratio, reach_limited=not strict_rhythm)
    robot = rhythm.robot
    results = []
    for target in targets:
        t0 = time.perf_counter()
        res = rhythm.solve(target, scapula=not no_scapula)
        elapsed = time.perf_counter() - t0
        arm = robot.arm_joints(target.side)
        results.append(
            {
                "arm": target.side,
                "converged": res.converged,
                "position_error_m": res.final.position_error,
                "orientation_error_rad": res.final.orientation_error,
                "joints": robot.as_dict(res.final.qpos, arm),
                "stages": {
                    "fixed_scapula": robot.as_dict(res.fixed_scapula.qpos, arm),
                    "final": robot.as_dict(res.final.qpos, arm),
                },
                "clipped": list(res.clipped),
                "rhythm_scale": res.rhythm_scale,
                "time_s": elapsed,
            }
        )
    atomic_write_json(
        output, {"rhythm_ratio": rhythm.ratio, "scapula": not no_scapula, "results": results}
    )
    n_ok = sum(r["converged"] for r in results)
    n_limited = sum(r["rhythm_scale"] < 1.0 for r in results)
    limited = f" ({n_limited} with the rhythm limited to reach)" if n_limited else ""
    say(f"{n_ok}/{len(results)} targets converged{limited}; wrote {output}")


@lru_cache(maxsize=1)
def _hand_ik():
    """One hand IK per process (building it takes ~0.2 s); ``RhythmIK`` adds ratio and limit."""
    from bodyimage.posture.ik import HandIK

    return HandIK()


@app.command("table1")
def table1_command(
    output: Path | None = typer.Option(None, "--output", help="Also write the JSON (radians)."),
) -> None:
    """The paper's Table I: right hand at the wheel's grip point, without and with the scapula."""
    from bodyimage.io import atomic_write_json, check_output_file
    from bodyimage.posture.table1 import TABLE1_JOINTS, table1

    if output is not None:
        check_output_file(output)
    result = table1()
    table = Table(title=f"Table I (right hand at the wheel grip, A = {result['rhythm_ratio']:.4f})")
    table.add_column("")
    short = {"scapula": "sc", "shoulder": "sh", "roll": "r", "yaw": "y", "elbow": "elbow"}
    for j in TABLE1_JOINTS:
        parts = j.split("_")
        label = "elbow" if parts[0] == "elbow" else f"{short[parts[0]]}-{short[parts[1]]}"
        table.add_column(f"{label} [deg]", justify="right")
    table.add_column("hand err [mm]", justify="right")
    for row in result["rows"]:
        table.add_row(
            row["label"],
            *(f"{np.degrees(row[j]):.2f}" for j in TABLE1_JOINTS),
            f"{row['hand_error_m'] * 1e3:.2e}",
        )
    console.print(table)
    say(
        f"hands {result['hand_distance_m'] * 1e3:.2e} mm apart; glenohumeral and elbow angles "
        f"smaller with the scapula: {result['finding']['moves_less']}"
    )
    if output is not None:
        atomic_write_json(output, result)
        say(f"wrote {output}")


def default_cache_dir() -> Path:
    """Where pretrained body images are cached (``$BODYIMAGE_CACHE`` or ~/.cache/bodyimage)."""
    import os

    return Path(os.environ.get("BODYIMAGE_CACHE", Path.home() / ".cache" / "bodyimage"))


def progress_bars():
    """A rich progress display and a ``(stage, done, total, note)`` callback: one bar a stage."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bars = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[note]}"),
        TimeElapsedColumn(),
        console=console,
    )
    tasks: dict[str, int] = {}

    def update(stage: str, done: int, total: int, note: str) -> None:
        if stage not in tasks:
            tasks[stage] = bars.add_task(stage, total=total, note="")
        bars.update(tasks[stage], completed=done, total=total, note=note)

    return bars, update


@app.command("learn")
def learn_command(
    seed: int = seed_option(),
    postures: int = typer.Option(300, min=1, help="Postures to collect."),
    output: Path = typer.Option(..., "--output", "-o", help="Output folder."),
    resume: bool = typer.Option(False, help="Continue the run saved in the output folder."),
    per_round: int = typer.Option(50, min=1, help="Postures between network updates."),
    relative_to: str = typer.Option(
        "object", help="Hand pose estimate: object (the method) or camera (ablation)."
    ),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
) -> None:
    """Online self-body-image learning from vision on the simulated robot (wheel removed)."""
    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.io import check_output_dir

    config = LearningConfig(
        postures=postures,
        postures_per_round=per_round,
        relative_to=relative_to,
        severity=severity,
    )
    check_output_dir(output)
    bars, update = progress_bars()
    with bars:
        run = LearningRun(
            seed,
            output,
            config,
            cache_dir=cache or default_cache_dir(),
            progress=lambda done, total, note: update(f"learning, seed {seed}", done, total, note),
            warn=lambda message: say(f"warning: {message}"),
        )
        metrics = run.run(resume=resume)
    geo, fin = metrics["geometric"], metrics["final"]
    say(
        f"hand error (median): geometric {geo['hand_error_mm_median']:.1f} mm -> learned "
        f"{fin['hand_error_mm_median']:.1f} mm; joint error (RMS): "
        f"{geo['joint_error_deg_rms']:.2f} -> {fin['joint_error_deg_rms']:.2f} deg"
    )
    say(f"wrote {output}/metrics.json, body_image.pt, teacher_data.npz, learning_curve.png")


@app.command("steer")
def steer_command(
    seed: int = seed_option(),
    body_image: str = typer.Option(
        "geometric", help="'geometric' (pretrained on the geometric model) or a learning folder."
    ),
    amplitude_deg: float = typer.Option(10.0, help="Wheel-angle amplitude A (deg)."),
    cycles: int = typer.Option(1, min=1, help="Cycles of 0 -> +A -> 0 -> -A -> 0."),
    output: Path = typer.Option(..., "--output", "-o", help="Output folder."),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
) -> None:
    """The steering-wheel experiment on the simulated robot: metrics.json and a wheel-angle plot."""
    from bodyimage.experiments.demo import steer_and_record
    from bodyimage.experiments.steering import SteeringConfig
    from bodyimage.io import check_output_dir
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    config = SteeringConfig(amplitude_deg=amplitude_deg, cycles=cycles, severity=severity)
    robot = RobotModel()
    if body_image == "geometric":
        check_output_dir(output)
        image = pretrain(robot, PretrainConfig(), cache or default_cache_dir())[0]
    else:
        image = BodyImage.load(Path(body_image), robot)
        check_output_dir(output)
    bars, update = progress_bars()
    with bars:
        metrics, _ = steer_and_record(
            seed,
            image,
            body_image,
            config,
            output,
            None,
            lambda done, total, note: update(f"steering, seed {seed}", done, total, note),
        )
    lost = (
        f"{metrics['grip_lost_side']} hand came off at {metrics['grip_lost_at_s']:.2f} s"
        if metrics["grip_lost"]
        else "no hand came off"
    )
    say(
        f"{lost}; wheel {metrics['wheel_angle_min_deg']:+.1f} .. "
        f"{metrics['wheel_angle_max_deg']:+.1f} deg; tracking RMS "
        + (
            "n/a (no time with both hands on)"
            if metrics["tracking_rms_deg"] is None
            else f"{metrics['tracking_rms_deg']:.2f} deg"
        )
    )
    say(f"wrote {output}/metrics.json, wheel_angle.png")


@app.command("demo")
def demo_command(
    seed: int = seed_option(),
    output: Path = typer.Option(Path("out/demo"), "--output", "-o", help="Output folder."),
    quick: bool = typer.Option(False, help="A short version (fewer postures, shorter runs)."),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
) -> None:
    """The main job, end to end: pretrain, steer (geometric), learn, steer (learned), report."""
    from bodyimage.experiments.demo import run_demo
    from bodyimage.io import check_output_dir
    from bodyimage.sim.deform import check_severity

    check_severity(severity)
    check_output_dir(output)
    bars, update = progress_bars()
    with bars:
        metrics = run_demo(
            seed, output, quick, cache or default_cache_dir(), update, severity=severity
        )
    b, a = metrics["before"], metrics["after"]
    say(
        f"geometric: grip lost {b['grip_lost']}; learned: grip lost {a['grip_lost']}, "
        f"wheel {a['wheel_angle_min_deg']:+.1f} .. {a['wheel_angle_max_deg']:+.1f} deg"
    )
    say(f"report: {output / 'report.html'}")


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
