"""Outputs that are not regular files (issue 30, row 1): a FIFO or a character device is written
directly, a symbolic link is written through (its target replaced atomically, the link kept), a
folder, a block device, a socket or a looping link is refused, and none of them is ever replaced
by a regular file. Only nodes made in ``tmp_path`` are written: never the real /dev/null."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.io import atomic_write_bytes, atomic_write_json, check_output_file, write_new_file
from bodyimage.posture.files import open_output
from cli_helpers import failed
from fuzz_helpers import FifoReader, char_device, kind

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ROOT / "examples" / "ik_targets.json"
runner = CliRunner()


def _no_temporaries(*folders: Path) -> None:
    for folder in folders:
        left = [p.name for p in folder.iterdir() if p.name.startswith(".")]
        assert left == [], left


@pytest.fixture()
def out(tmp_path) -> Path:
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


@pytest.fixture()
def elsewhere(tmp_path) -> Path:
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    return folder


def _write_bytes(path: Path, payload: bytes) -> None:
    atomic_write_bytes(path, payload)


def _write_json(path: Path, payload: bytes) -> None:
    atomic_write_json(path, json.loads(payload))


def _write_stream(path: Path, payload: bytes) -> None:
    with open_output(path) as stream:  # what `ik -o` writes with
        stream.write(payload.decode())


WRITERS = [_write_bytes, _write_json, _write_stream]
PAYLOAD = json.dumps({"new": [1, 2, 3]}, indent=2).encode() + b"\n"


# ------------------------------------------------------------------------------ the writers


@pytest.mark.parametrize("write", WRITERS)
def test_a_fifo_is_written_not_replaced(out, write):
    fifo = out / "pipe.json"
    os.mkfifo(fifo)
    reader = FifoReader(fifo)
    try:
        write(fifo, PAYLOAD)
    finally:
        received = reader.received()
    assert kind(fifo) == "FIFO"
    assert received == PAYLOAD
    _no_temporaries(out)


@pytest.mark.parametrize("write", WRITERS)
@pytest.mark.parametrize("relative", [True, False])
def test_a_symlink_is_written_through(out, elsewhere, write, relative):
    target = elsewhere / "target.json"
    target.write_bytes(b"old\n")
    link = out / "result.json"
    os.symlink(os.path.relpath(target, out) if relative else target, link)
    before = os.readlink(link)
    write(link, PAYLOAD)
    assert kind(link) == "LNK" and os.readlink(link) == before
    assert kind(target) == "REG" and target.read_bytes() == PAYLOAD
    _no_temporaries(out, elsewhere)


@pytest.mark.parametrize("write", WRITERS)
def test_a_dangling_symlink_creates_its_target(out, elsewhere, write):
    target = elsewhere / "new.json"
    link = out / "result.json"
    os.symlink(target, link)
    write(link, PAYLOAD)
    assert kind(link) == "LNK" and target.read_bytes() == PAYLOAD
    _no_temporaries(out, elsewhere)


def test_a_chain_of_symlinks_is_followed_to_the_end(out, elsewhere):
    target = elsewhere / "target.json"
    target.write_bytes(b"old\n")
    middle = elsewhere / "middle.json"
    os.symlink(target, middle)
    link = out / "result.json"
    os.symlink(middle, link)
    atomic_write_bytes(link, PAYLOAD)
    assert kind(link) == kind(middle) == "LNK"
    assert target.read_bytes() == PAYLOAD
    _no_temporaries(out, elsewhere)


@pytest.mark.parametrize("write", WRITERS)
def test_a_character_device_is_written_not_replaced(out, write):
    node = char_device(out / "null")
    rdev = os.lstat(node).st_rdev
    write(node, PAYLOAD)
    assert kind(node) == "CHR" and os.lstat(node).st_rdev == rdev
    _no_temporaries(out)


def test_a_symlink_to_a_fifo_or_a_device_stays_a_link(out, elsewhere):
    fifo = elsewhere / "pipe"
    os.mkfifo(fifo)
    link = out / "to-pipe.json"
    os.symlink(fifo, link)
    reader = FifoReader(fifo)
    try:
        atomic_write_bytes(link, PAYLOAD)
    finally:
        received = reader.received()
    assert received == PAYLOAD
    assert kind(link) == "LNK" and kind(fifo) == "FIFO"
    node = char_device(elsewhere / "null")
    os.symlink(node, out / "to-null.json")
    atomic_write_bytes(out / "to-null.json", PAYLOAD)
    assert kind(out / "to-null.json") == "LNK" and kind(node) == "CHR"
    _no_temporaries(out, elsewhere)


def test_a_link_to_a_pipe_without_a_name(out):
    """/dev/stdout and /proc/self/fd/N: a link whose target has no name of its own."""
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("no /proc/self/fd")
    read_end, write_end = os.pipe()
    try:
        link = out / "stdout.json"
        os.symlink(f"/proc/self/fd/{write_end}", link)
        atomic_write_bytes(link, PAYLOAD)
        os.close(write_end)
        write_end = -1
        assert kind(link) == "LNK"
        assert os.read(read_end, 1 << 16) == PAYLOAD
    finally:
        os.close(read_end)
        if write_end >= 0:
            os.close(write_end)
    _no_temporaries(out)


def test_a_full_device_fails_and_stays(out):
    node = char_device(out / "full", minor=7)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_bytes(node, PAYLOAD)
    assert kind(node) == "CHR"
    _no_temporaries(out)


@pytest.mark.parametrize("write", WRITERS)
def test_a_folder_is_refused(out, elsewhere, write):
    folder = out / "folder.json"
    folder.mkdir()
    link = out / "link-to-folder.json"
    os.symlink(elsewhere, link)
    for path in (folder, link):
        with pytest.raises(InvalidInputError, match="is a folder"):
            write(path, PAYLOAD)
    assert kind(folder) == "DIR" and kind(link) == "LNK"
    assert list(folder.iterdir()) == [] and list(elsewhere.iterdir()) == []
    _no_temporaries(out)


def test_a_socket_and_a_block_device_are_refused(out):
    sock = out / "socket"
    os.mknod(sock, stat.S_IFSOCK | 0o666)
    with pytest.raises(InvalidInputError, match="socket"):
        atomic_write_bytes(sock, PAYLOAD)
    assert kind(sock) == "SOCK"
    block = out / "block"
    try:  # device 0:0 has no driver: nothing could be written even if it were opened
        os.mknod(block, stat.S_IFBLK | 0o600, os.makedev(0, 0))
    except PermissionError:
        pass
    else:
        with pytest.raises(InvalidInputError, match="block device"):
            atomic_write_bytes(block, PAYLOAD)
        assert kind(block) == "BLK"
    _no_temporaries(out)


def test_a_looping_symlink_is_refused(out):
    loop = out / "loop.json"
    os.symlink(loop.name, loop)
    with pytest.raises(InvalidInputError, match=str(loop)):
        atomic_write_bytes(loop, PAYLOAD)
    with pytest.raises(InvalidInputError, match=str(loop)):
        check_output_file(loop)
    assert kind(loop) == "LNK"
    _no_temporaries(out)


def test_write_new_file_never_replaces(out):
    fifo = out / "pipe"
    os.mkfifo(fifo)
    link = out / "link"
    os.symlink(out / "absent", link)
    for path in (fifo, link):
        with pytest.raises(FileExistsError):
            write_new_file(path, PAYLOAD)
    assert kind(fifo) == "FIFO" and kind(link) == "LNK" and not (out / "absent").exists()


def test_check_output_file_accepts_the_special_outputs(out, elsewhere):
    fifo = out / "pipe"
    os.mkfifo(fifo)
    os.symlink(elsewhere / "target.json", out / "link.json")
    for path in (fifo, out / "link.json"):
        assert check_output_file(path) == path
    assert kind(fifo) == "FIFO" and kind(out / "link.json") == "LNK"
    _no_temporaries(out, elsewhere)


def test_a_video_is_written_through_a_symlink_and_refused_for_a_fifo(out, elsewhere):
    """The video recorder renames its encoder's file: onto a link's target, never a FIFO."""
    import numpy as np

    from bodyimage.report.video import VideoRecorder

    target = elsewhere / "steering.mp4"
    target.write_bytes(b"old")
    link = out / "steering.mp4"
    os.symlink(target, link)
    with VideoRecorder(link, fps=10.0, size=(16, 16)) as video:
        for shade in (0, 128):
            video.add(np.full((16, 16, 3), shade, dtype=np.uint8))
    assert kind(link) == "LNK" and target.read_bytes()[4:8] == b"ftyp"
    fifo = out / "pipe.mp4"
    os.mkfifo(fifo)
    with pytest.raises(InvalidInputError, match="FIFO or a device"):
        VideoRecorder(fifo, fps=10.0, size=(16, 16))
    assert kind(fifo) == "FIFO"
    _no_temporaries(out, elsewhere)


# ------------------------------------------------------------------------------ the commands

COMMANDS = {
    "ik": ["ik", "--input", str(TARGETS), "-o"],
    "table1": ["table1", "-o"],
}


def _check_output(command: str, data: bytes) -> None:
    document = json.loads(data)
    assert ("results" if command == "ik" else "rows") in document


@pytest.mark.parametrize("command", COMMANDS)
def test_command_writes_a_fifo(out, command):
    fifo = out / "result.json"
    os.mkfifo(fifo)
    reader = FifoReader(fifo)
    try:
        result = runner.invoke(app, [*COMMANDS[command], str(fifo)])
    finally:
        received = reader.received()
    assert result.exit_code == 0, result.output
    assert kind(fifo) == "FIFO"
    _check_output(command, received)
    _no_temporaries(out)


@pytest.mark.parametrize("command", COMMANDS)
def test_command_writes_through_a_symlink(out, elsewhere, command):
    target = elsewhere / "target.json"
    target.write_bytes(b"old\n")
    link = out / "result.json"
    os.symlink(target, link)
    # The file behind the link exists: it is replaced with --overwrite only.
    failed(runner.invoke(app, [*COMMANDS[command], str(link)]), str(link), "exists")
    assert target.read_bytes() == b"old\n"
    result = runner.invoke(app, [*COMMANDS[command], str(link), "--overwrite"])
    assert result.exit_code == 0, result.output
    assert kind(link) == "LNK" and os.readlink(link) == str(target)
    _check_output(command, target.read_bytes())
    _no_temporaries(out, elsewhere)


@pytest.mark.parametrize("command", COMMANDS)
def test_command_writes_a_character_device(out, command):
    node = char_device(out / "null")
    result = runner.invoke(app, [*COMMANDS[command], str(node)])
    assert result.exit_code == 0, result.output
    assert kind(node) == "CHR"
    _no_temporaries(out)


def test_command_on_a_full_device_fails_cleanly(out):
    node = char_device(out / "full", minor=7)
    failed(runner.invoke(app, [*COMMANDS["ik"], str(node)]), str(node), "No space left")
    assert kind(node) == "CHR"
    _no_temporaries(out)


@pytest.mark.parametrize("command", COMMANDS)
def test_command_refuses_a_link_to_a_folder(out, elsewhere, command):
    link = out / "result.json"
    os.symlink(elsewhere, link)
    failed(runner.invoke(app, [*COMMANDS[command], str(link)]), str(link), "is a folder")
    assert kind(link) == "LNK" and list(elsewhere.iterdir()) == []
    _no_temporaries(out)
