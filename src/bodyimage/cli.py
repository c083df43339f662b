"""The ``bodyimage`` command."""

from __future__ import annotations

import os
import select
import signal
import stat
import sys
import threading
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import NoReturn

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text
from typer.core import TyperGroup

from bodyimage.exceptions import BodyImageError, InvalidInputError, Terminated

#: ``ctx.meta`` key of the ``--debug`` flag.
DEBUG_KEY = "bodyimage.debug"
#: ``ctx.meta`` key of the ``--robot`` given before the command.
ROBOT_KEY = "bodyimage.robot"
#: The commands that run the simulated robot, which is built for Kengoro only.
PLANT_COMMANDS = ("learn", "steer", "demo", "view", "sweep")
_CLICK = {c.__name__: c for c in typer.BadParameter.__mro__}
#: What click and typer raise on purpose (usage errors, exits): they pass through the guard.
_CLI_CONTROL = (typer.Exit, typer.Abort, _CLICK["ClickException"])
_USAGE_ERROR = _CLICK["UsageError"]


def one_line(text: str) -> str:
    """``text`` on one line: every line break (``\\n``, ``\\r``, and the others Python splits
    lines at) and the blanks around it become one space."""
    return " ".join(part.strip() for part in text.strip().splitlines() if part.strip())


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
    return one_line(text)


def _usage_failure(exc) -> None:
    """A command line that does not parse: one line (``bodyimage`` alone still shows the help)."""
    if type(exc).__name__ == "NoArgsIsHelpError":
        raise exc
    from bodyimage.formats import cut

    where = exc.ctx.command_path if exc.ctx is not None else "bodyimage"
    # Cut short: click quotes what it could not parse whole (extra arguments after `--`).
    fail(f"{cut(exc.format_message(), 300)} (see `{where} --help`)")


#: Exit status of a run stopped by Ctrl-C (SIGINT): 128 + 2, as a shell reports a program the
#: signal killed. SIGTERM gives 143 and SIGHUP 129 (:class:`Terminated`).
INTERRUPTED_STATUS = 130
#: The signals that stop a run as Ctrl-C does (:func:`stop_signals`), and the line said then
#: (Windows has no SIGHUP).
STOP_SIGNALS = {signal.SIGTERM: "terminated"} | (
    {signal.SIGHUP: "hung up"} if hasattr(signal, "SIGHUP") else {}
)
#: Exit status once the reader of standard output went away (``bodyimage ... | head``): 1, as
#: the Python docs recommend ("Note on SIGPIPE"); nothing is said.
OUTPUT_CLOSED_STATUS = 1


@contextmanager
def stop_signals():
    """While the command runs, SIGTERM and SIGHUP (:data:`STOP_SIGNALS`) raise
    :class:`Terminated` where the command is, as Ctrl-C raises ``KeyboardInterrupt``: its
    ``with`` blocks unwind (a temporary output file is removed) and it ends with one line and
    exit status 128 + the signal's number (143, 129). A second such signal kills at once.

    Installed by the command only (:meth:`GuardedGroup.main`), never on import, and given back
    at the end. A signal that is ignored (SIGHUP under ``nohup``) or already handled is left as
    it is, and so is a command run off the main thread (signal handlers live on the main
    thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        signal.signal(signum, signal.SIG_DFL)  # asked twice: the default, at once
        raise Terminated(signum)

    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    ours = [signum for signum, handler in previous.items() if handler == signal.SIG_DFL]
    for signum in ours:
        signal.signal(signum, stop)
    try:
        yield
    finally:
        for signum in ours:
            signal.signal(signum, previous[signum])


def stdout_gone(exc: BaseException) -> bool:
    """Whether ``exc`` says that the reader of standard output went away (``... | head``): a
    broken pipe that names no file (an output file's errors name it), with standard output a
    pipe or a socket that nobody reads any more."""
    if not isinstance(exc, BrokenPipeError) or exc.filename is not None:
        return False
    try:
        fd = sys.stdout.fileno()
        mode = os.fstat(fd).st_mode
    except (AttributeError, OSError, ValueError):  # not a file (tests capture it)
        return False
    if not (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):
        return False
    if not hasattr(select, "poll"):
        return True
    poll = select.poll()
    poll.register(fd, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poll.poll(0))


def _release(exc: BaseException) -> None:
    """Drop the variables of the finished frames ``exc`` (and the exceptions it chains) went
    through, so that what they held half done (the reader of the input, suspended in a
    generator) is closed now, while Python is whole. Otherwise a frame can outlive the command
    (a module that keeps an exception of its own, as PyOpenGL does, keeps alive the frames it
    was imported from) and be closed at Python's shutdown: "Exception ignored in ..."."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        traceback.clear_frames(exc.__traceback__)
        exc = exc.__cause__ or exc.__context__


def _end(status: int, line: str | None = None, quiet_stdout: bool = False) -> NoReturn:
    """Leave the command with exit status ``status`` after saying ``line`` (on stderr).
    ``quiet_stdout``: the reader of standard output is gone; what is left to write on it goes
    to the null device, not to an error at Python's shutdown (the Python docs' "Note on
    SIGPIPE")."""
    if quiet_stdout:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (AttributeError, OSError, ValueError):
            pass
    if line is not None:
        try:
            typer.echo(line, err=True)
        except OSError:  # the terminal is gone (SIGHUP): the status says it
            pass
    raise typer.Exit(code=status)


def _flush_stdout() -> None:
    stream = sys.stdout
    if stream is not None and not getattr(stream, "closed", False):
        stream.flush()


def _stopped(exc: KeyboardInterrupt) -> tuple[int, str]:
    """Exit status and line of a run stopped by Ctrl-C, SIGTERM or SIGHUP."""
    if isinstance(exc, Terminated):
        return exc.exit_status, STOP_SIGNALS.get(exc.signum, "terminated")
    return INTERRUPTED_STATUS, "interrupted"


class GuardedGroup(TyperGroup):
    """The command group: an error anywhere below it becomes one line on stderr and exit status
    2, never a traceback (``--debug`` or ``BODYIMAGE_DEBUG=1`` lets the traceback through).

    Stopped from outside, it ends without a traceback either: Ctrl-C (SIGINT) with the line
    ``interrupted`` and status 130, SIGTERM with ``terminated`` and 143, SIGHUP with ``hung up``
    and 129, all once the outputs being written have removed their temporary files; the reader
    of its standard output gone (``bodyimage ik ... -o - | head``), silently with status 1."""

    def main(self, *args, **kwargs):
        with stop_signals():
            return super().main(*args, **kwargs)

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except _USAGE_ERROR as exc:
            _usage_failure(exc)
        except KeyboardInterrupt as exc:
            _release(exc)
            _end(*_stopped(exc))

    def invoke(self, ctx):
        try:
            result = super().invoke(ctx)
            _flush_stdout()  # a reader gone is met here, not at Python's shutdown
            return result
        except _USAGE_ERROR as exc:
            _usage_failure(exc)
        except _CLI_CONTROL:
            raise
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM or SIGHUP (stop_signals)
            _release(exc)
            _end(*_stopped(exc))
        except Exception as exc:
            if stdout_gone(exc):
                _release(exc)
                _end(OUTPUT_CLOSED_STATUS, quiet_stdout=True)
            if ctx.meta.get(DEBUG_KEY) or os.environ.get("BODYIMAGE_DEBUG") == "1":
                raise
            _release(exc)
            fail(describe_error(exc))


app = typer.Typer(
    cls=GuardedGroup,
    help="Toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    epilog="Exit status: 0 when done; 2 on an error (one line on standard error); 1 when the "
    "reader of standard output goes away (`bodyimage ik ... -o - | head`: nothing more is "
    "written or said) or when tasks of `sweep` failed; 130 on Ctrl-C (SIGINT), 143 on SIGTERM "
    "and 129 on SIGHUP, with the line `interrupted`, `terminated` or `hung up`, once the output "
    "being written is removed (an existing output file stays as it was).",
)
model_app = typer.Typer(
    help="Inspect and render the nominal robot model.", no_args_is_help=True, rich_markup_mode=None
)
app.add_typer(model_app, name="model")

console = Console(highlight=False)


def say(text: str, talk: Console | None = None) -> None:
    """Print a message as it is (brackets in it are text, not markup), on ``talk`` (default:
    standard output)."""
    (talk or console).print(text, markup=False, highlight=False, soft_wrap=True)


def seed_option():
    """The ``--seed`` option: a simulated robot's deformation seed, a whole number ≥ 0."""
    return typer.Option(0, min=0, help="Which simulated robot (deformation seed, 0 or more).")


#: The ``--robot`` option of the group and of every command: a robot description (TOML,
#: docs/robot.md); Kengoro without it.
ROBOT_OPTION = typer.Option(
    None,
    "--robot",
    help="Robot description (TOML, docs/robot.md); default: Kengoro, the packaged robot.",
)


def _debug(ctx: typer.Context, value: bool) -> bool:
    """``--debug`` given (before or after the command's name): tracebacks are shown."""
    if value:
        ctx.meta[DEBUG_KEY] = True  # ctx.meta is shared by the group and its commands
    return value


#: The ``--debug`` option of the group and of every command, so that it works on either side of
#: the command's name as ``--robot`` does (:class:`GuardedGroup` reads it from ``ctx.meta``).
DEBUG_OPTION = typer.Option(
    False,
    "--debug",
    callback=_debug,
    is_eager=True,
    help="On an error, show the traceback instead of one line.",
)


#: The ``--record`` option of the commands that run the simulated robot (docs/architecture.md,
#: "Recordings").
RECORD_OPTION = typer.Option(
    None,
    "--record",
    help="Also write a Rerun recording of the run (a .rrd file: the robot in 3-D, the head "
    "camera, the hands' poses, time series, learning events; `bodyimage view --recording "
    "FILE` opens it). Needs pip install 'bodyimage[rerun]'.",
)


def robot_path(ctx: typer.Context | None, path: Path | None = None) -> Path | None:
    """The robot description a command was given (its ``--robot``, else the group's), None for
    Kengoro."""
    if path is None and ctx is not None:
        path = ctx.find_root().meta.get(ROBOT_KEY)
    return path


def load_robot(ctx: typer.Context | None, path: Path | None = None):
    """The robot a command works on: its ``--robot`` FILE, else the one given before the
    command (``bodyimage --robot FILE ...``), else Kengoro. One instance, handed to everything
    the command runs."""
    path = robot_path(ctx, path)
    if path is None:
        from bodyimage.robot.model import default_robot

        return default_robot()  # the packaged Kengoro, once per process
    from bodyimage.robot.model import RobotModel

    return RobotModel.from_file(path)


def plant_robot(ctx: typer.Context, path: Path | None, command: str):
    """:func:`load_robot` for a command that runs the simulated robot on the wheel: Kengoro only
    (a clear error for any other robot, docs/robot.md, "What needs Kengoro")."""
    what = f"`bodyimage {command}` runs the simulated robot on the wheel, which"
    return load_robot(ctx, path).require_kengoro(what)


def task_robot(ctx: typer.Context, path: Path | None, task: str | None):
    """(robot, task) for a command that runs the simulated robot on a task (robot/reach.py,
    TASKS): the wheel by default for Kengoro, reach for any other robot; the wheel on another
    robot is a clear error."""
    robot = load_robot(ctx, path)
    task = task or ("wheel" if robot.is_kengoro else "reach")
    # robot/reach.py's TASKS, not imported: it loads OpenCV, which a refused run never needs
    # (tests/test_huge_inputs.py bounds a refusal's memory).
    if task not in ("wheel", "reach"):
        fail(f"unknown task {task!r}; choose wheel or reach.")
    if task == "wheel" and not robot.is_kengoro:
        fail(
            f"the wheel task is Kengoro's (docs/robot.md, 'What needs Kengoro'); "
            f"{robot.name!r} runs --task reach."
        )
    from bodyimage.sim.simulable import check_simulable

    check_simulable(robot)  # before a pretraining of minutes, not after
    return robot, task


def task_option():
    """--task: what the simulated robot does (docs/architecture.md, "Tasks")."""
    return typer.Option(
        None,
        help="wheel (Kengoro's steering wheel; its default) or reach (any robot: hand targets "
        "around the initial posture, a marker board as the object; the default for a robot "
        "other than Kengoro).",
    )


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
    debug: bool = DEBUG_OPTION,
    robot: Path | None = ROBOT_OPTION,
) -> None:
    """Toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex).

    Every command works on the robot of --robot FILE (docs/robot.md), Kengoro by default."""
    ctx.meta[ROBOT_KEY] = robot
    from bodyimage.caches import use_user_numba_cache
    from bodyimage.report.render import select_offscreen_gl

    select_offscreen_gl()  # before any command imports mujoco
    use_user_numba_cache()  # before any command imports a module compiled with Numba


def severity_option():
    """The ``--severity`` option of the commands that build a simulated robot."""
    from bodyimage.sim.severity import DEFAULT_SEVERITY, MAX_SEVERITY

    return typer.Option(
        DEFAULT_SEVERITY,
        help=f"How wrong the simulated robot is against its geometric model: 0 = ideal, "
        f"{DEFAULT_SEVERITY:g} = the default robot (the physical estimates), at most "
        f"{MAX_SEVERITY:g}.",
    )


def grip_squeeze_option(wheel_only: bool = False):
    """The ``--grip-squeeze`` option of the commands that put the hands on the wheel; with
    ``wheel_only`` (a command of either task) its default is None, so that not giving it is
    told apart, and the help says the task."""
    from bodyimage.sim.squeeze import FINGER_SQUEEZE, GRIP_SQUEEZE_RANGE

    lo, hi = GRIP_SQUEEZE_RANGE
    unset = f"; default {FINGER_SQUEEZE:g} N; the wheel task only" if wheel_only else ""
    return typer.Option(
        None if wheel_only else FINGER_SQUEEZE,
        help=f"The hands' squeeze on the rim, N: the finger motors' current limit, an operator's "
        f"setting ({lo:g} to {hi:g} N; sim/squeeze.py{unset}).",
    )


def network_option():
    """--network: the body image's network type (selfimage/network.py, NETWORK_TYPES)."""
    return typer.Option(
        "one-hidden-layer",
        help="The body image's network type: one-hidden-layer (the paper's, 64 tanh units) or "
        "two-hidden-layers (32 and 32); its geometric pretraining is of that type.",
    )


def check_record(record: Path | None, overwrite: bool, task: str = "wheel") -> None:
    """Before any work: the Rerun SDK is there and the recording ``record`` can be written (an
    existing one only with ``overwrite``); nothing of Rerun is imported without ``record``.
    The recorder draws the wheel task's scene (Kengoro's markers and wheel): the reach task is
    refused."""
    if record is None:
        return
    if task != "wheel":
        fail("--record records the wheel task (Kengoro's); the reach task has no recorder yet.")
    from bodyimage.io import existing_output
    from bodyimage.report.rerun import check_recording_path, rerun_module

    rerun_module()
    check_recording_path(record)
    if not overwrite and existing_output(record) is not None:
        fail(f"recording {record} exists; --overwrite replaces it, or choose another --record.")


@contextmanager
def recorders(record: Path | None, name: str, robot, kind: str = "learning"):
    """The observers of a run (``kind``: ``learning`` or ``steering``; ``name``: what it is,
    after "bodyimage ") that write the recording ``record`` (none without one; Rerun is not
    imported then), written when the block ends without an error."""
    if record is None:
        yield []
        return
    from bodyimage.experiments.rerun_recording import recorders as run_recorders
    from bodyimage.report.rerun import RecordingFile

    name = f"bodyimage {name}"
    with RecordingFile(record, name) as recording:
        yield run_recorders(recording, robot, [("", kind, name)])


def say_recorded(record: Path | None) -> None:
    """Where a run's recording went, and how to open it (nothing without one)."""
    if record is not None:
        say(f"wrote {record} (bodyimage view --recording {record})")


def procedure_option(more: str = ""):
    """--procedure: the rhythm procedure (posture/rhythm.py, PROCEDURES); ``more``: what the
    command does with it."""
    return typer.Option(
        "paper",
        "--procedure",
        help="The rhythm procedure: paper (its four steps: the scapula at A × the shoulder "
        "angle solved with the scapula held) or coupled (one solve holding the rhythm on the "
        "final posture, within the ranges of scapula and shoulder: reaches every target a "
        "posture on the rhythm reaches)." + more,
    )


def check_procedure(procedure: str) -> None:
    """Refuse a ``--procedure`` that is not one of ``posture.rhythm.PROCEDURES``."""
    from bodyimage.formats import excerpt
    from bodyimage.posture.rhythm import PROCEDURES

    if procedure not in PROCEDURES:
        raise InvalidInputError(
            f"--procedure must be {' or '.join(PROCEDURES)}; got {excerpt(procedure)}."
        )


def fail(message: str) -> None:
    """Print an error (one line, on stderr, as plain text) and exit with status 2."""
    line = one_line(str(message))
    typer.echo(f"error: {line}", err=True)
    raise typer.Exit(code=2)


def refuse_used_folder(output: Path, overwrite: bool, alternatives: str = "") -> None:
    """Stop before any work (one line, exit status 2) where the output folder ``output`` holds
    anything and ``overwrite`` (``--overwrite``) is not given: a run never replaces another's
    files by accident. ``alternatives``: what else the command offers, said before
    ``--overwrite``."""
    from bodyimage.io import folder_in_use

    if not overwrite and folder_in_use(output):
        fail(
            f"{output} is not empty; {alternatives}--overwrite replaces what it holds, or choose "
            "another --output."
        )


def refuse_existing_file(output: Path, overwrite: bool) -> None:
    """Stop before any work (one line, exit status 2) where writing the output file ``output``
    would replace an existing file (also at the end of a link) and ``overwrite`` is not given.
    A FIFO or a character device is written in place, not replaced, and is never refused."""
    from bodyimage.io import existing_output

    found = None if overwrite else existing_output(output)
    if found is not None:
        link = "" if found == output else f" (a link to {found})"
        fail(f"output {output}{link} exists; --overwrite replaces it, or choose another --output.")


def overwrite_file_option():
    """The ``--overwrite`` option of the commands that write one output file."""
    return typer.Option(
        False,
        help="Replace an existing output file (default: refuse; standard output, a FIFO or a "
        "device is written in any case).",
    )


@model_app.command("info")
def model_info(
    ctx: typer.Context,
    model_path: Path | None = typer.Option(
        None, "--model", help="MJCF file (default: the robot description's model)."
    ),
    as_json: bool = typer.Option(
        False, "--json", help="Print JSON instead of tables (docs/formats.md, model_info)."
    ),
    run_pretraining: bool = typer.Option(
        False,
        "--pretrain",
        help="Pretrain the body image on the geometric model if the cache has no pretraining "
        "of this robot yet (minutes), to report each group's fit.",
    ),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """The robot (name, body frame, camera, tensions) and its model's joints, muscles, groups
    (with each network's size and its pretraining's fit), arms and masses, as tables (or
    JSON)."""
    import json

    from bodyimage.robot.model import RobotModel

    robot = load_robot(ctx, robot_file)
    if model_path is not None:
        robot = RobotModel(model_path, description=robot.description)
    info = model_description(robot)
    add_pretraining(info, robot, cache, run_pretraining)
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    for table in (_robot_table, _joints_table, _groups_table, _arms_table, _bodies_table):
        print_whole(table(info))


def add_pretraining(info: dict, robot, cache: Path | None, run: bool) -> None:
    """Each group's network size and its pretraining's fit (deg RMS on held-out geometric
    samples, from the pretraining cache; with ``run``, pretrained first where the cache has
    none) into the ``model info`` document ``info``."""
    from bodyimage.selfimage.pretrain import (
        FIT_WARNING_DEG,
        PretrainConfig,
        cached_report,
        pretrain,
    )

    config = PretrainConfig.for_robot(robot)
    folder = Path(cache) if cache is not None else default_cache_dir()
    report = cached_report(robot, config, folder) if folder.is_dir() else None
    if report is None and run:
        report = pretrain(robot, config, pretraining_cache(cache, robot))[1]
    fits = {} if report is None else report.fit_rms_deg
    for group in info["groups"]:
        group["hidden"] = config.hidden_of(group["name"])
        group["fit_rms_deg"] = fits.get(group["name"])
    samples = None if report is None else "held-out" if report.heldout_rms_deg else "training"
    info["pretraining"] = {
        "network": config.network,
        "pretrained": report is not None,
        "fit_samples": samples,
        "fit_warning_deg": FIT_WARNING_DEG,
    }


def _robot_table(info: dict) -> Table:
    """The robot: name, description, body frame, head camera, rhythm ratio, tensions, mass."""
    about = Table(title="Robot", show_header=False)
    about.add_column("", no_wrap=True)
    about.add_column("", no_wrap=True)
    tensions = info["tensions"]
    for label, value in (
        ("robot", info["robot"]["name"]),
        ("description", info["robot"]["description"] or "-"),
        ("body frame", f"{info['body_frame']} (the body whose frame targets are given in)"),
        ("head camera", info["head_camera"]),
        ("rhythm", _rhythm_words(info)),
        (
            "working tensions (N)",
            "{:g} to {:g} (normal use; pretraining)".format(*tensions["working_N"]),
        ),
        (
            "holding tensions (N)",
            "{:g} to {:g} (bounds of control's QP)".format(*tensions["holding_N"]),
        ),
        ("total mass (kg)", f"{info['total_mass_kg']:.2f}"),
    ):
        about.add_row(label, Text(str(value)))
    return about


def _rhythm_words(info: dict) -> str:
    """What the arms' rhythm is: the ratio A, or the model's coupling (``rhythm = "model"``)."""
    ratio = f"ratio A = {info['rhythm_ratio']:.4f} (scapula angle = A x shoulder angle)"
    kinds = {a["rhythm_kind"] for a in info["arms"]}
    if kinds == {"model"}:
        return "the model's joint equalities (rhythm = \"model\")"
    if "model" in kinds:
        return f"{ratio}; the model's joint equalities on an arm with rhythm = \"model\""
    return ratio


def _drive_words(joint: dict) -> str:
    """A joint's drive in words: muscles, servo, none, or its coupling to its partner."""
    c = joint.get("coupled_to")
    if joint["drive"] != "coupled" or c is None:
        return joint["drive"]
    if c["joint"] is None:
        return "coupled: held fixed"
    a = c["coefficients"]
    if a[0] == 0 and not any(a[2:]) and c["reference_deg"] == c["partner_reference_deg"] == 0:
        return f"coupled: {a[1]:g} x {c['joint']}"
    return f"coupled to {c['joint']} (polycoef)"


def _joints_table(info: dict) -> Table:
    """The joints: limits, keyframes (deg) and drive."""
    # Names are never cut, whatever the terminal's width (no_wrap + their full width).
    joints = Table(title="Joints (angles in degrees)")
    width = max(len(j["name"]) for j in info["joints"])
    joints.add_column("joint", no_wrap=True, min_width=width)
    for col in ("min (deg)", "max (deg)", "home (deg)", "initial (deg)"):
        joints.add_column(col, justify="right")
    joints.add_column("drive")
    for j in info["joints"]:
        joints.add_row(
            j["name"],
            f"{j['min_deg']:.1f}",
            f"{j['max_deg']:.1f}",
            f"{j['home_deg']:.1f}",
            f"{j['initial_deg']:.1f}",
            _drive_words(j),
        )
    return joints


def _groups_table(info: dict) -> Table:
    """The body image's muscle groups: joints, muscles, network size and pretraining fit."""
    pre = info["pretraining"]
    if pre["pretrained"]:
        note = f"fit: deg RMS on {pre['fit_samples']} geometric samples"
    else:
        note = "fit: not pretrained yet (model info --pretrain)"
    groups = Table(title="Muscle groups", caption=f"{pre['network']} networks; {note}")
    for col, key in (("group", "name"), ("joints", "joints"), ("muscles", "muscles")):
        longest = max(len(n) for g in info["groups"] for n in np.atleast_1d(g[key]))
        groups.add_column(col, no_wrap=True, min_width=longest)
    groups.add_column("hidden units", justify="right")
    groups.add_column("fit (deg)", justify="right", no_wrap=True)
    for g in info["groups"]:
        fit = g["fit_rms_deg"]
        shown = "-" if fit is None else f"{fit:.2f}"
        if fit is not None and fit > pre["fit_warning_deg"]:
            shown += f" (worse than {pre['fit_warning_deg']:g})"
        groups.add_row(
            g["name"], "\n".join(g["joints"]), "\n".join(g["muscles"]), str(g["hidden"]), shown
        )
    return groups


def _arms_table(info: dict) -> Table:
    """The arms: joints, hand site, scapula joints and their rhythm partners, servos."""
    arms = Table(title=f"Arms (rhythm: {_rhythm_words(info)})")
    for col in ("arm", "joints", "hand site", "scapula", "rhythm partner", "servos"):
        arms.add_column(col, no_wrap=True)
    for a in info["arms"]:
        partner = {p["scapula"]: p["shoulder"] for p in a["rhythm"]}
        arms.add_row(
            a["side"],
            "\n".join(a["joints"]),
            a["hand_site"],
            "\n".join(a["scapula"]),
            "\n".join(partner.get(j, "-") for j in a["scapula"]),
            "\n".join(a["servos"]),
        )
    return arms


def _bodies_table(info: dict) -> Table:
    """The bodies' masses and inertias."""
    bodies = Table(title=f"Bodies (total {info['total_mass_kg']:.2f} kg)")
    bodies.add_column("body", no_wrap=True, min_width=max(len(b["name"]) for b in info["bodies"]))
    for col in ("mass (kg)", "inertia diag (kg m²)"):
        bodies.add_column(col, justify="right")
    for b in info["bodies"]:
        bodies.add_row(
            b["name"], f"{b['mass_kg']:.2f}", " ".join(f"{x:.2e}" for x in b["inertia_diag_kg_m2"])
        )
    return bodies


def print_whole(table: Table, talk: Console | None = None) -> None:
    """Print ``table`` on ``talk`` (default: standard output) at its natural width even where
    the terminal is narrower (lines then wrap in the terminal instead of cells being cut
    short)."""
    talk = talk or console
    natural = talk.measure(table, options=talk.options.update(width=10_000)).maximum
    if natural <= talk.width:
        talk.print(table)
        return
    Console(file=talk.file, width=natural, force_terminal=talk.is_terminal).print(table)


def _joint_drives(robot, deg) -> dict[str, dict]:
    """Each joint's ``drive`` (and a coupled joint's ``coupled_to``) in ``model info --json``;
    ``deg`` converts radians as the document writes them."""
    from bodyimage.formats import tidy

    servo = set(robot.servo_joint_names)
    grouped = {j for g in robot.groups.values() for j in g.joints}
    coupled = {c.joint: c for side in robot.arms for c in robot.couplings(side)}
    out: dict[str, dict] = {}
    for name in robot.joint_names:
        if name in servo:
            out[name] = {"drive": "servo"}
        elif name in coupled:
            c = coupled[name]
            to = {
                "joint": c.partner,
                "coefficients": [tidy(x) for x in c.coefficients],
                "reference_deg": deg(c.reference),
                "partner_reference_deg": deg(c.partner_reference),
            }
            out[name] = {"drive": "coupled", "coupled_to": to}
        else:
            out[name] = {"drive": "muscles" if name in grouped else "none"}
    return out


def model_description(robot) -> dict:
    """The ``model info --json`` document (schema ``model_info``): degrees (to 1e-9), kg, kg m²,
    N, written without binary noise (:func:`bodyimage.formats.tidy`)."""
    from bodyimage.formats import FORMAT_VERSION, tidy

    def deg(rad: float) -> float:
        return tidy(np.degrees(rad), places=9)

    m = robot.model
    home, init = robot.keyframe("home"), robot.keyframe("initial")
    drive = _joint_drives(robot, deg)
    joints = [
        {
            "name": name,
            "min_deg": deg(lo),
            "max_deg": deg(hi),
            "home_deg": deg(home[i]),
            "initial_deg": deg(init[i]),
            **drive[name],
        }
        for name, (lo, hi), i in zip(
            robot.joint_names,
            robot.joint_limits(),
            robot.qpos_index(robot.joint_names),
            strict=True,
        )
    ]
    groups = [
        {"name": g.name, "arm": g.side, "joints": list(g.joints), "muscles": list(g.muscles)}
        for g in robot.groups.values()
    ]
    arms = [
        {
            "side": side,
            "joints": list(robot.arm_joints(side)),
            "hand_site": robot.hand_site(side),
            "scapula": list(robot.scapula_joints(side)),
            "rhythm": [{"scapula": a, "shoulder": b} for a, b in robot.rhythm_pairs(side)],
            "rhythm_kind": "model" if robot.arm(side).rhythm_model else "ratio",
            "servos": list(robot.servo_joints(side)),
        }
        for side in robot.arms
    ]
    source = robot.description.source
    bodies = [
        {
            "name": robot.body_names[b],
            "mass_kg": tidy(m.body_mass[b]),
            "inertia_diag_kg_m2": [tidy(x) for x in m.body_inertia[b]],
        }
        for b in range(1, m.nbody)
    ]
    return {
        "format_version": FORMAT_VERSION,
        "robot": {"name": robot.name, "description": None if source is None else str(source)},
        "body_frame": robot.body_frame,
        "head_camera": robot.head_camera,
        "joints": joints,
        "groups": groups,
        "arms": arms,
        "rhythm_ratio": robot.rhythm_ratio,
        "tensions": {
            "working_N": [tidy(x) for x in robot.working_tensions],
            "holding_N": [tidy(x) for x in robot.holding_tensions],
        },
        "bodies": bodies,
        "total_mass_kg": tidy(robot.total_mass),
    }


@model_app.command("render")
def model_render(
    ctx: typer.Context,
    output: Path = typer.Option(Path("out/render"), "--output", "-o", help="Folder for the PNGs."),
    keyframe: str = typer.Option("initial", help="Keyframe to show (home or initial)."),
    width: int = typer.Option(640, min=64, max=4096, help="Image width in pixels."),
    height: int = typer.Option(480, min=48, max=4096, help="Image height in pixels."),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """PNG images of the robot from the head camera and from the scene's outside camera (if
    the robot description's scene has one)."""
    import mujoco

    from bodyimage.io import output_folder
    from bodyimage.report.render import render_camera, save_png
    from bodyimage.robot.model import RobotModel

    robot = load_robot(ctx, robot_file)
    scene = RobotModel(robot.scene_path, description=robot.description)
    data = mujoco.MjData(scene.model)
    data.qpos[:] = scene.keyframe(keyframe)
    mujoco.mj_forward(scene.model, data)
    cameras = [robot.head_camera]
    if mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, "outside") >= 0:
        cameras.append("outside")
    with output_folder(output):
        for cam in cameras:
            img = render_camera(scene.model, data, cam, width, height)
            path = save_png(img, output / f"{keyframe}_{cam}.png")
            say(f"wrote {path}")


@app.command("ik")
def ik_command(
    ctx: typer.Context,
    input_path: Path = typer.Option(
        ...,
        "--input",
        help="TARGETS.json, or TARGETS.jsonl (one target a line; - reads standard input). Body "
        "frame, metres.",
    ),
    output: Path = typer.Option(
        ...,
        "--output",
        "-o",
        help="RESULT.json, or RESULT.jsonl (a header line, then one result a line; - writes "
        "standard output). An existing file is refused without --overwrite.",
    ),
    overwrite: bool = overwrite_file_option(),
    no_scapula: bool = typer.Option(False, "--no-scapula", help="Stop after the fixed-scapula IK."),
    rhythm_ratio: float | None = typer.Option(
        None, "--rhythm-ratio", help="Rhythm ratio A (default: the robot description's)."
    ),
    strict_rhythm: bool = typer.Option(
        False,
        "--strict-rhythm",
        help="Always apply the full rhythm, even where it leaves the target out of reach "
        "(default: apply the largest share that reaches it, reported as rhythm_scale).",
    ),
    procedure: str = procedure_option(),
    workers: int = typer.Option(
        1,
        "--workers",
        min=1,
        max=256,
        help="Processes solving targets (results keep the input's order).",
    ),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """Hand-pose IK with the scapulohumeral rhythm for each target of a file.

    Results are written as they are solved, in constant memory (JSON Lines input), and the output
    file appears whole at the end: stopped before (Ctrl-C, SIGTERM, SIGHUP), no part of it is
    left (a file it would replace stays as it was). With -o -, a reader that stops reading
    (`| head`) ends the command quietly, with exit status 1. Formats: docs/formats.md (schemas
    ik_target, ik_targets, ik_result).
    """
    from bodyimage.io import check_output_file
    from bodyimage.posture import files

    check_procedure(procedure)
    to_stdout = str(output) == files.STDIO
    if not to_stdout:
        check_output_file(output, *([] if str(input_path) == files.STDIO else [input_path]))
        refuse_existing_file(output, overwrite)
    robot = load_robot(ctx, robot_file)
    path = robot_path(ctx, robot_file)
    spec = files.SolverSpec(
        None if path is None else str(Path(path).resolve()),
        rhythm_ratio,
        reach_limited=not strict_rhythm,
        scapula=not no_scapula,
        procedure=procedure,
    )
    rhythm = spec.build(_hand_ik(robot))  # the cached hand IK (fuzzing runs ik in-process)
    targets = files.read_targets(input_path, robot.arms)
    tally = IKTally()
    # With the results on standard output, everything said goes to standard error.
    talk = Console(stderr=True, highlight=False) if to_stdout else console
    with _ik_progress(talk) as advance, files.open_output(output) as stream:
        records = files.solve_all(targets, spec, rhythm, workers)
        files.write_results(
            stream,
            files.result_header(rhythm.ratio, spec, rhythm.model_rhythm_arms),
            records,
            lines=files.is_lines(output),
            on_record=lambda r: (tally.add(r), advance()),
        )
    where = "standard output" if to_stdout else str(output)
    for line in tally.lines(where):
        talk.print(line, markup=False, highlight=False, soft_wrap=True)


@dataclass
class IKTally:
    """What ``ik`` says at the end: counts, and the first failures (memory stays bounded)."""

    shown: int = 20
    total: int = 0
    converged: int = 0
    limited: int = 0
    failures: list[str] = field(default_factory=list)
    more_failures: int = 0

    def add(self, r: dict) -> None:
        self.total += 1
        self.converged += bool(r["converged"])
        self.limited += r["rhythm_scale"] < 1.0
        if r["converged"]:
            return
        if len(self.failures) < self.shown:
            self.failures.append(
                f"target {r['index']} ({r['arm']} arm): {r['failure'].replace('_', ' ')}, "
                f"hand {r['position_error_mm']:.1f} mm from the target"
            )
        else:
            self.more_failures += 1

    def lines(self, where: str) -> list[str]:
        limited = f" ({self.limited} with the rhythm limited to reach)" if self.limited else ""
        out = [f"{self.converged}/{self.total} targets converged{limited}; wrote {where}"]
        out += self.failures
        if self.more_failures:
            out.append(f"... and {self.more_failures} more target(s) not reached (see `failure`)")
        return out


@contextmanager
def _ik_progress(talk: Console):
    """A progress line while targets are solved (on a terminal only; the count is not known
    ahead for streamed input)."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    bars = Progress(
        SpinnerColumn(),
        TextColumn("{task.completed} targets solved"),
        TimeElapsedColumn(),
        console=talk,
        transient=True,
        disable=not talk.is_terminal,
    )
    with bars:
        task = bars.add_task("ik", total=None)
        yield lambda: bars.advance(task)


@lru_cache(maxsize=1)
def _hand_ik(robot):
    """One hand IK per robot (building it takes ~0.2 s); ``RhythmIK`` adds ratio and limit."""
    from bodyimage.posture.ik import HandIK

    return HandIK(robot)


@app.command("table1")
def table1_command(
    ctx: typer.Context,
    output: Path | None = typer.Option(
        None,
        "--output",
        "-o",
        help="Also write the JSON (docs/formats.md, schema table1); - writes it to standard "
        "output (the table then goes to standard error). An existing file is refused without "
        "--overwrite.",
    ),
    overwrite: bool = overwrite_file_option(),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """The paper's Table I: one hand target without and with the scapula (Kengoro: the right
    hand at the wheel's grip point; another robot: its description's table1)."""
    from bodyimage.io import atomic_write_json, check_output_file, json_bytes
    from bodyimage.posture.files import STDIO
    from bodyimage.posture.rhythm import RhythmIK
    from bodyimage.posture.table1 import table1

    to_stdout = output is not None and str(output) == STDIO
    if output is not None and not to_stdout:
        check_output_file(output)
        refuse_existing_file(output, overwrite)
    # With the JSON on standard output, the table and what is said go to standard error.
    talk = Console(stderr=True, highlight=False) if to_stdout else console
    robot = load_robot(ctx, robot_file)
    result = table1(RhythmIK(_hand_ik(robot)))
    where = {"wheel": "at the wheel grip", "initial": "where keyframe 'initial' puts it"}
    aim = where.get(robot.table1.target, "at the description's target")
    table = Table(title=f"Table I ({result['side']} hand {aim}, A = {result['rhythm_ratio']:.4f})")
    table.add_column("")
    for label in result["columns"]:
        # Text, not markup: "[deg]" is the unit, not a style.
        table.add_column(Text(f"{_column_label(label)} [deg]"), justify="right", no_wrap=True)
    table.add_column(Text("hand err [mm]"), justify="right", no_wrap=True)
    for i, row in enumerate(result["rows"]):
        table.add_row(
            row["label"],
            *(f"{row['angles_deg'][c]:.2f}" for c in result["columns"]),
            f"{row['hand_error_mm']:.2e}",
            end_section=i == len(result["rows"]) - 1,
        )
    finding = result["finding"]
    less = finding["moves_less"]  # the columns outside the scapula
    table.add_row(
        "smaller with the scapula",
        *(("yes" if less[c] else "no") if c in less else "-" for c in result["columns"]),
        "",
    )
    print_whole(table, talk)
    say(
        f"hands {result['hand_distance_m'] * 1e3:.2e} mm and "
        f"{np.degrees(result['hand_rotation_rad']):.2e} deg apart: same hand pose: "
        f"{'yes' if finding['same_hand_pose'] else 'no'}",
        talk,
    )
    if to_stdout:
        typer.echo(json_bytes(result).decode(), nl=False)
        say("wrote standard output", talk)
    elif output is not None:
        atomic_write_json(output, result)
        say(f"wrote {output}")


def _column_label(name: str) -> str:
    """A Table I column's header: Kengoro's joint names short (``scapula_roll``: ``sc-r``), any
    other name as it is."""
    short = {"scapula": "sc", "shoulder": "sh", "roll": "r", "yaw": "y", "pitch": "p"}
    parts = name.split("_")
    if parts[0] == "elbow":
        return "elbow"
    if len(parts) == 2 and all(p in short for p in parts):
        return f"{short[parts[0]]}-{short[parts[1]]}"
    return name


def default_cache_dir() -> Path:
    """Where pretrained body images are cached: ``$BODYIMAGE_CACHE``, else
    ``$XDG_CACHE_HOME/bodyimage`` or ``~/.cache/bodyimage`` (:mod:`bodyimage.caches`)."""
    from bodyimage.caches import pretraining_cache_dir

    return pretraining_cache_dir()


def pretraining_cache(cache: Path | None, robot) -> Path:
    """The pretraining cache folder (``--cache``, else :func:`default_cache_dir`), checked before
    any work as an output folder is (a folder that files can be created in, or that can be
    created; nothing is created here): the pretraining writes it only after minutes. A folder
    that cannot be written is accepted where it already holds the pretraining of ``robot`` (a
    shared, read-only cache)."""
    from bodyimage.io import check_output_dir

    folder = Path(cache) if cache is not None else default_cache_dir()
    try:
        return check_output_dir(folder, "pretraining cache folder")
    except InvalidInputError:
        from bodyimage.selfimage.pretrain import PretrainConfig, cache_key

        entry = folder / f"pretrain-{cache_key(robot, PretrainConfig.for_robot(robot))}"
        if folder.is_dir() and (entry / "body_image.json").is_file():
            return folder
        raise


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


#: ``learn``'s camera frames per estimate and its fault injection.
FRAMES_OPTION = typer.Option(
    2,
    min=1,
    max=4,
    help="Camera frames per estimate; a hand pose counts once two agree (1: one frame, "
    "unchecked).",
)
CORRUPT_FRAMES_OPTION = typer.Option(
    0.0,
    min=0.0,
    max=1.0,
    help="Fault injection: share of camera frames corrupted (shift, zoom, occlusion, "
    "swapped marker, blur, noise) before the software sees them.",
)


@app.command("learn")
def learn_command(
    ctx: typer.Context,
    seed: int = seed_option(),
    postures: int = typer.Option(300, min=1, help="Postures to collect."),
    output: Path = typer.Option(..., "--output", "-o", help="Output folder."),
    resume: bool = typer.Option(
        False,
        help="Continue the run saved in the output folder (refused where there is nothing to "
        "resume).",
    ),
    overwrite: bool = typer.Option(
        False, help="Replace what a non-empty output folder holds (default: refuse)."
    ),
    per_round: int = typer.Option(
        50, min=1, help="Postures between evaluations (one row of the learning curve)."
    ),
    relative_to: str = typer.Option(
        "object", help="Hand pose estimate: object (the method) or camera (ablation)."
    ),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
    frames: int = FRAMES_OPTION,
    corrupt_frames: float = CORRUPT_FRAMES_OPTION,
    network: str = network_option(),
    task: str | None = task_option(),
    procedure: str = procedure_option(
        " Posture generation and the teacher's joint-angle estimate use the same one."
    ),
    record: Path | None = RECORD_OPTION,
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """Online self-body-image learning from vision on the simulated robot (the wheel task: with
    the wheel removed; the reach task: with the marker board)."""
    from bodyimage.io import output_folder

    check_procedure(procedure)
    robot, task = task_robot(ctx, robot_file, task)
    _check_learning_folder(output, resume, overwrite)
    check_record(record, overwrite, task)
    from bodyimage.experiments.learning import LearningConfig, LearningRun

    config = LearningConfig(
        postures=postures,
        postures_per_round=per_round,
        relative_to=relative_to,
        severity=severity,
        min_frames=frames,
        corrupt_frames=corrupt_frames,
        network=network,
        estimator_ik="coupled-rhythm" if procedure == "coupled" else "rhythm",
    )
    cache = pretraining_cache(cache, robot)
    bars, update = progress_bars()
    with output_folder(output), bars, recorders(record, f"learn, seed {seed}", robot) as watch:
        run = LearningRun(
            seed,
            output,
            config,
            cache_dir=cache,
            progress=lambda done, total, note: update(f"learning, seed {seed}", done, total, note),
            warn=lambda message: say(f"warning: {message}"),
            robot=robot,
            task=task,
            observers=watch,
        )
        result = run.run(resume=resume)
    _say_learned(result, output, corrupt_frames > 0, record)


def _check_learning_folder(output: Path, resume: bool, overwrite: bool) -> None:
    """Refuse contradictory options, a resume with nothing to resume or a damaged checkpoint,
    a used folder."""
    from bodyimage.checkpoint import has_checkpoint, read_checkpoint

    if resume and overwrite:
        fail("--resume and --overwrite contradict each other; choose one.")
    if resume and not has_checkpoint(output):
        why = "it holds no checkpoint (a run saves one after each round)"
        why = "it is a file, not a folder" if output.is_file() else why
        why = why if output.exists() else "the folder does not exist"
        fail(f"nothing to resume in {output}: {why}; run without --resume to start a new run.")
    if resume:
        # Every file of the checkpoint checked against its manifest (in bounded memory) before
        # the learning code and its pretraining are loaded: a damaged one is refused at once.
        read_checkpoint(output)
    else:
        refuse_used_folder(output, overwrite, "--resume continues the run saved there, ")


def _say_learned(result, output: Path, corrupted: bool, record: Path | None = None) -> None:
    """What a learning run did, in three lines: the errors, the corrupted frames, the files
    (and its recording, ``record``)."""
    geo, fin = result.geometric, result.final
    say(
        f"hand error (median): geometric {geo.hand_error_mm_median:.1f} mm -> learned "
        f"{fin.hand_error_mm_median:.1f} mm; joint error (RMS): "
        f"{geo.joint_error_deg_rms:.2f} -> {fin.joint_error_deg_rms:.2f} deg"
    )
    fr = result.frames
    if corrupted:
        say(
            f"corrupted frames: {fr['corrupted']} arm-frames, {fr['harmful']} harmful "
            f"(> {fr['harm_threshold_mm']:.0f} mm), {fr['harmful_rejected']} of them rejected; "
            f"clean arm-frames rejected: {fr['clean_rejected']} of {fr['clean']}"
        )
    say(
        f"wrote {output}/metrics.json, body_image.pt, teacher_data.npz, trace.csv, "
        "learning_curve.png"
    )
    say_recorded(record)


#: A saved body image's files, what its reader calls them, and the most bytes it reads of each
#: (``selfimage.body_image``: ``WEIGHTS_FILE``, ``METADATA_FILE``; not imported here, it imports
#: torch).
BODY_IMAGE_FILES = {
    "body_image.json": ("Body image metadata", "MAX_JSON_BYTES"),
    "body_image.pt": ("Body image weights", "MAX_WEIGHTS_BYTES"),
}


def check_body_image_sizes(name: str) -> None:
    """Refuse, before the learning code (and torch) is loaded, a body image folder ``name``
    (``--body-image``) whose files are larger than their reader reads (``io.check_input_size``):
    a huge file costs no memory. ``geometric`` and everything else is left to the reader."""
    from bodyimage import io

    if name == "geometric":
        return
    folder = Path(name)
    folder = folder.parent if folder.suffix in (".pt", ".json") else folder
    for file, (what, limit) in BODY_IMAGE_FILES.items():
        io.check_input_size(folder / file, what, getattr(io, limit))


def load_body_image(name: str, robot, cache: Path | None):
    """``geometric`` (pretrained on the geometric model, cached) or a learning folder's image."""
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    if name == "geometric":
        return pretrain(robot, PretrainConfig.for_robot(robot), pretraining_cache(cache, robot))[0]
    return BodyImage.load(Path(name), robot)


@app.command("steer")
def steer_command(
    ctx: typer.Context,
    seed: int = seed_option(),
    body_image: str = typer.Option(
        "geometric", help="'geometric' (pretrained on the geometric model) or a learning folder."
    ),
    amplitude_deg: float | None = typer.Option(
        None, help="The wheel task: wheel-angle amplitude A (deg; default 10). Not for reach."
    ),
    amplitude_mm: float | None = typer.Option(
        None,
        help="The reach task: how far the hand target moves from the initial hand pose, along "
        "the body's y, then its z (mm; default 30). Not for the wheel.",
    ),
    cycles: int = typer.Option(
        1, min=1, help="Cycles of 0 -> +A -> 0 -> -A -> 0 (reach: one such sweep per axis)."
    ),
    output: Path = typer.Option(..., "--output", "-o", help="Output folder."),
    overwrite: bool = typer.Option(
        False,
        help="Write into a non-empty output folder, replacing its metrics.json, trace.csv and "
        "wheel_angle.png or hand_error.png (default: refuse).",
    ),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
    grip_squeeze: float | None = grip_squeeze_option(wheel_only=True),
    task: str | None = task_option(),
    record: Path | None = RECORD_OPTION,
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """The steering-wheel experiment on the simulated robot (metrics.json, trace.csv and a
    wheel-angle plot), or with --task reach the hand tracking a moving target (metrics.json,
    trace.csv and a hand-error plot). --amplitude-deg and --grip-squeeze are the wheel's,
    --amplitude-mm the reach task's: the other task refuses them."""
    from bodyimage.io import check_output_dir, output_folder

    robot, task = task_robot(ctx, robot_file, task)
    _refuse_other_tasks_options(task, amplitude_deg, amplitude_mm, grip_squeeze)
    refuse_used_folder(output, overwrite)
    check_body_image_sizes(body_image)
    check_record(record, overwrite, task)
    config = _steer_config(task, amplitude_deg, amplitude_mm, grip_squeeze, cycles, severity)
    if body_image == "geometric":  # before the pretraining, which may take minutes
        check_output_dir(output)
        pretraining_cache(cache, robot)
    image = load_body_image(body_image, robot, cache)
    bars, update = progress_bars()
    name = f"steer, seed {seed}, {body_image} body image"
    with output_folder(output), bars, recorders(record, name, robot, "steering") as watch:
        run = _record_reach if task == "reach" else _record_wheel
        result = run(
            seed,
            image,
            body_image,
            config,
            output,
            lambda done, total, note: update(f"steering, seed {seed}", done, total, note),
            watch,
        )
    _say_steered(task, result, output, record)


def _say_steered(task: str, result, output: Path, record: Path | None) -> None:
    """What a steering or reaching run did, and the files it wrote."""
    if task == "reach":
        say(result.in_words())
        say(f"wrote {output}/metrics.json, trace.csv, hand_error.png")
        return
    lost = (
        f"{result.grip_lost.side} hand came off at {result.grip_lost.at_s:.2f} s"
        if result.grip_lost is not None
        else "no hand came off"
    )
    say(
        f"{lost}; wheel {result.wheel_angle_min_deg:+.1f} .. "
        f"{result.wheel_angle_max_deg:+.1f} deg; tracking RMS "
        + (
            "n/a (no time with both hands on)"
            if result.tracking_rms_deg is None
            else f"{result.tracking_rms_deg:.2f} deg"
        )
    )
    say(f"wrote {output}/metrics.json, trace.csv, wheel_angle.png")
    say_recorded(record)


def _refuse_other_tasks_options(
    task: str, amplitude_deg: float | None, amplitude_mm: float | None, squeeze: float | None
) -> None:
    """Refuse, before any work, an option of ``steer`` that belongs to the other task."""
    if task == "reach":
        options = (("--amplitude-deg", amplitude_deg), ("--grip-squeeze", squeeze))
        given = [name for name, value in options if value is not None]
        if given:
            fail(
                f"{' and '.join(given)} belong to the wheel task; the reach task moves the hand "
                "target by --amplitude-mm."
            )
    elif amplitude_mm is not None:
        fail("--amplitude-mm belongs to the reach task; the wheel turns by --amplitude-deg.")


def _steer_config(
    task: str,
    amplitude_deg: float | None,
    amplitude_mm: float | None,
    grip_squeeze: float | None,
    cycles: int,
    severity: float,
):
    """The protocol of ``steer``'s task (checked before any work): a ``ReachingConfig`` or a
    ``SteeringConfig``, the defaults where an option was not given."""
    if task == "reach":
        from bodyimage.experiments.reaching import ReachingConfig

        amplitude = ReachingConfig.amplitude_mm if amplitude_mm is None else amplitude_mm
        return ReachingConfig(amplitude_mm=amplitude, cycles=cycles, severity=severity)
    from bodyimage.experiments.steering import SteeringConfig
    from bodyimage.sim.squeeze import FINGER_SQUEEZE

    return SteeringConfig(
        amplitude_deg=SteeringConfig.amplitude_deg if amplitude_deg is None else amplitude_deg,
        cycles=cycles,
        severity=severity,
        grip_squeeze=FINGER_SQUEEZE if grip_squeeze is None else grip_squeeze,
    )


def _record_wheel(seed: int, image, name: str, config, output: Path, progress, observers=()):
    """The steering-wheel run of ``steer``: its files in ``output``; returns its result.
    ``observers``: the run's ``SteeringObserver`` hooks (a Rerun recorder)."""
    from bodyimage.experiments.demo import steer_and_record

    return steer_and_record(seed, image, name, config, output, None, progress, observers)[0]


def _record_reach(seed: int, image, name: str, config, output: Path, progress, observers=()):
    """The reach task's run of ``steer``: its files in ``output``; returns its result (no
    observers: ``check_record`` refuses a recording of it)."""
    from bodyimage.experiments.reaching import reach_and_record

    return reach_and_record(seed, image, name, config, output, progress)[0]


@app.command("view")
def view_command(
    ctx: typer.Context,
    seed: int = seed_option(),
    body_image: str = typer.Option(
        "geometric", help="'geometric' (pretrained on the geometric model) or a learning folder."
    ),
    amplitude_deg: float = typer.Option(10.0, help="Wheel-angle amplitude A (deg)."),
    speed: float = typer.Option(1.0, min=0.05, max=10.0, help="Playback speed (1 = real time)."),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
    grip_squeeze: float = grip_squeeze_option(),
    recording: Path | None = typer.Option(
        None,
        "--recording",
        help="Open this Rerun recording (.rrd, from --record) in Rerun's viewer instead.",
    ),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """Watch the steering protocol in MuJoCo's interactive viewer (space pauses), or open a
    recording in Rerun's viewer (--recording)."""
    from bodyimage.sim.viewer import PlantViewer, ViewerClosed, display_available

    if recording is not None:
        _view_recording(recording, display_available())
        return
    robot = plant_robot(ctx, robot_file, "view")
    check_body_image_sizes(body_image)
    if not display_available():
        fail(
            "no display: the viewer needs a screen (DISPLAY or WAYLAND_DISPLAY is not set); "
            "`bodyimage demo` writes a video of the runs instead."
        )
    from bodyimage.experiments.steering import SteeringConfig, run_steering

    viewer: list[PlantViewer] = []

    def show(plant) -> None:
        if not viewer:
            viewer.append(PlantViewer(plant, speed))
        viewer[0].show()

    config = SteeringConfig(
        amplitude_deg=amplitude_deg, severity=severity, grip_squeeze=grip_squeeze
    )
    image = load_body_image(body_image, robot, cache)
    say("space: pause / resume; close the window to stop")
    try:
        result, _ = run_steering(seed, image, config, body_image, show)
    except ViewerClosed:
        say("viewer closed")
        return
    finally:
        for v in viewer:
            v.close()
    say(
        f"wheel {result.wheel_angle_min_deg:+.1f} .. "
        f"{result.wheel_angle_max_deg:+.1f} deg; "
        f"a hand came off: {'yes' if result.grip_lost is not None else 'no'}"
    )


def _view_recording(recording: Path, display: bool) -> None:
    """Open ``recording`` in Rerun's viewer (with a ``display``) until the viewer is closed."""
    from bodyimage.report.rerun import check_recording_file, view_recording

    check_recording_file(recording)
    if not display:
        fail(
            "no display: Rerun's viewer needs a screen (DISPLAY or WAYLAND_DISPLAY is not set); "
            f"`python -m rerun_cli --web-viewer {recording}` serves it to a browser instead."
        )
    status = view_recording(recording)
    if status != 0:
        fail(f"Rerun's viewer ended with status {status}.")


@app.command("demo")
def demo_command(
    ctx: typer.Context,
    seed: int = seed_option(),
    output: Path = typer.Option(Path("out/demo"), "--output", "-o", help="Output folder."),
    overwrite: bool = typer.Option(
        False,
        help="Write into an output folder that holds anything but a previous demo's output "
        "(default: refuse). A previous demo's output is replaced without it, so that "
        "`make demo` can run again.",
    ),
    quick: bool = typer.Option(False, help="A short version (fewer postures, shorter runs)."),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    severity: float = severity_option(),
    grip_squeeze: float = grip_squeeze_option(),
    record: Path | None = RECORD_OPTION,
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """The main job, end to end: pretrain, steer (geometric), learn, steer (learned), report."""
    from bodyimage.experiments.demo import holds_a_demo, run_demo
    from bodyimage.io import output_folder
    from bodyimage.sim.severity import check_severity
    from bodyimage.sim.squeeze import check_squeeze

    robot = plant_robot(ctx, robot_file, "demo")
    refuse_used_folder(output, overwrite or holds_a_demo(output))
    check_record(record, overwrite or holds_a_demo(output))
    check_severity(severity)
    check_squeeze(grip_squeeze)
    cache = pretraining_cache(cache, robot)
    bars, update = progress_bars()
    with output_folder(output), bars:
        result = run_demo(
            seed,
            output,
            quick,
            cache,
            update,
            severity=severity,
            robot=robot,
            grip_squeeze=grip_squeeze,
            record=record,
        )
    b, a = result.before, result.after
    say(
        f"geometric: grip lost {b.grip_lost is not None}; learned: grip lost "
        f"{a.grip_lost is not None}, "
        f"wheel {a.wheel_angle_min_deg:+.1f} .. {a.wheel_angle_max_deg:+.1f} deg"
    )
    say(f"report: {output / 'report.html'}")


#: The most parallel sweep tasks. Each local worker is a whole process holding its own robot
#: model and learner, so a worker count is bounded by the cores and memory of one machine: 256 is
#: above the core count of any machine the local backend is meant for, and far below the count
#: (100 000 in issue 30) that exhausts memory starting processes. A fixed bound, unlike a multiple
#: of os.cpu_count(), gives the same answer on every machine, and does not refuse a Ray cluster
#: (whose cores are not this machine's) a sensible count.
MAX_SWEEP_WORKERS = 256


@app.command("sweep")
def sweep_command(
    ctx: typer.Context,
    seeds: str = typer.Option("0-9", help="Robots: e.g. 0-9, or 0,3,5, or 0-4,10."),
    conditions: list[str] = typer.Option(
        ["paper"], "--condition", "-c", help="Condition(s) to compare (repeat the option)."
    ),
    severities: list[float] = typer.Option([1.0], "--severity", help="Severity (repeatable)."),
    postures: int = typer.Option(300, min=1, help="Learning postures per robot."),
    amplitude_deg: float = typer.Option(10.0, help="Steering amplitude, deg."),
    workers: int = typer.Option(
        2, min=1, help=f"Parallel tasks (local backend; at most {MAX_SWEEP_WORKERS})."
    ),
    backend: str = typer.Option("local", help="local (worker processes) or ray."),
    address: str | None = typer.Option(None, help="Ray cluster address (default: a local Ray)."),
    quick: bool = typer.Option(False, help="The demo's reduced settings (for trials)."),
    grip_squeeze: float = grip_squeeze_option(),
    network: str = network_option(),
    output: Path = typer.Option(Path("out/sweep"), "--output", "-o", help="Output folder."),
    cache: Path | None = typer.Option(None, help="Pretraining cache folder."),
    list_conditions: bool = typer.Option(False, help="List the conditions and exit."),
    debug: bool = DEBUG_OPTION,
    robot_file: Path | None = ROBOT_OPTION,
) -> None:
    """The paper's experiment over many robots: learn and steer per seed x condition x severity.

    Resumable: tasks finished in the output folder with the same settings are kept.
    """
    from bodyimage.experiments.sweep import (
        CONDITIONS,
        SweepSettings,
        check_backend,
        parse_seeds,
        run_sweep,
        write_outputs,
    )

    _check_workers(workers)  # before anything is built
    if list_conditions:
        for c in CONDITIONS.values():
            say(f"{c.name}: {c.description}")
        raise typer.Exit()
    from bodyimage.io import output_folder

    robot = plant_robot(ctx, robot_file, "sweep")  # every task builds Kengoro (sweep.py)
    check_backend(backend)

    settings = SweepSettings(
        seeds=parse_seeds(seeds),
        conditions=tuple(conditions),
        severities=tuple(severities),
        postures=postures,
        amplitude_deg=amplitude_deg,
        quick=quick,
        grip_squeeze=grip_squeeze,
        network=network,
    )
    cache = pretraining_cache(cache, robot)
    bars, show = _sweep_progress(workers)
    with output_folder(output), bars:
        records = run_sweep(settings, output, workers, backend, address, cache, show)
        summary = write_outputs(output, settings, records)
    if _say_swept(summary, records, output):
        raise typer.Exit(code=1)


def _sweep_progress(workers: int):
    """A sweep's progress bar and the callback that moves it (tasks done, running, failed,
    kept, and the time left at ``workers`` in parallel)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    bars = Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[note]}"),
        console=console,
    )
    bar = bars.add_task("sweep", total=None, note="")

    def show(state) -> None:
        eta = state.eta_s(workers)
        note = f"{state.running} running, {state.failed} failed, {state.kept} kept" + (
            "" if eta is None else f", ~{eta / 60:.0f} min left"
        )
        bars.update(
            bar, total=state.total, completed=state.kept + state.done + state.failed, note=note
        )

    return bars, show


def _check_workers(workers: int) -> None:
    """Refuse more parallel sweep tasks than :data:`MAX_SWEEP_WORKERS`."""
    if workers > MAX_SWEEP_WORKERS:
        raise InvalidInputError(
            f"--workers {workers} is too many: a sweep runs at most {MAX_SWEEP_WORKERS} tasks at "
            "once (each is a process with its own robot model and learner)."
        )


def _say_swept(summary: dict, records: list[dict], output: Path) -> bool:
    """What a sweep found, per condition and severity, and which tasks failed; True if any."""
    failed = [r["task"] for r in records if r["status"] != "ok"]
    for cond, per_sev in summary["conditions"].items():
        for sev, v in per_sev.items():
            if v.get("robots"):
                b, a = v["lost_before"], v["lost_after"]
                say(
                    f"{cond}, severity {sev}: {b['lost']}/{b['robots']} robots lose the wheel "
                    f"with the geometric body image, {a['lost']}/{a['robots']} after learning"
                )
    if failed:
        say(f"{len(failed)} task(s) failed: {', '.join(failed)}")
    say(f"report: {output / 'report.html'}")
    return bool(failed)


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
