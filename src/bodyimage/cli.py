"""The ``bodyimage`` command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from bodyimage.exceptions import BodyImageError

app = typer.Typer(
    help="Toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
model_app = typer.Typer(help="Inspect and render the nominal robot model.", no_args_is_help=True)
app.add_typer(model_app, name="model")

console = Console()


def fail(message: str) -> None:
    """Print an error and exit with status 2."""
    console.print(f"[bold red]error:[/] {message}")
    raise typer.Exit(code=2)


@model_app.command("info")
def model_info(
    model_path: Path | None = typer.Option(None, "--model", help="MJCF file (default: packaged)."),
) -> None:
    """Joints, muscles, groups and masses of the robot model, as tables."""
    from bodyimage.robot.model import RobotModel

    try:
        robot = RobotModel(model_path)
    except BodyImageError as exc:
        fail(str(exc))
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

    from bodyimage.report.render import render_camera, save_png
    from bodyimage.robot.model import RobotModel, default_scene_path

    try:
        robot = RobotModel(default_scene_path())
        data = mujoco.MjData(robot.model)
        data.qpos[:] = robot.keyframe(keyframe)
        mujoco.mj_forward(robot.model, data)
        for cam in ("head_camera", "outside"):
            img = render_camera(robot.model, data, cam, width, height)
            path = save_png(img, output / f"{keyframe}_{cam}.png")
            console.print(f"wrote {path}")
    except BodyImageError as exc:
        fail(str(exc))


@app.command("demo")
def demo(
    seed: int = typer.Option(0, help="Which simulated robot (deformation seed)."),
    output: Path = typer.Option(Path("out/demo"), "--output", "-o", help="Output folder."),
) -> None:
    """The main job, end to end: for now the model summary and its rendered views."""
    console.rule(f"bodyimage demo (seed {seed})")
    model_info(None)
    for key in ("home", "initial"):
        model_render(output, key, 640, 480)


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
