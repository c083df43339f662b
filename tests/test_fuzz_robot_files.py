"""Fuzzing robot descriptions (issue 30, round two): Kengoro's description, damaged, is read or
refused in one line naming the file.

Hypothesis (derandomized, a fixed number of examples) damages a copy of
``robot/kengoro.toml`` that lies beside copies of the MJCF files it names: a line deleted or
given twice, the value of a key replaced by one of another type or a hostile number (NaN,
infinity, a huge or negative number, an integer of 400 digits, an empty array, a nesting 10,000
deep), a name replaced by one the model does not have (or another of its names, or text that is
no name), a table given twice or renamed, the text cut short, bytes flipped, a byte order mark,
UTF-16, a NUL or text that is not UTF-8. The copy is then read the way every command reads it,
``bodyimage --robot FILE model info --json`` in-process: exit status 0 with a model description
whose every number is finite, or 2 with one line of bounded length naming the file; never a
traceback, never "unexpected".
"""

from __future__ import annotations

import json
import math
import re
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.io import json_loads
from bodyimage.robot.description import kengoro_path
from fuzz_helpers import fast_invocations, outcome, ram_folder

ROBOT_FILE_CASES = 800

runner = CliRunner()
SOURCE = kengoro_path()
TEXT = SOURCE.read_text()
LINES = TEXT.splitlines(keepends=True)
#: Lines that set a key (the first line of a multi-line array among them).
KEY_LINES = [i for i, line in enumerate(LINES) if re.match(r"^\s*[A-Za-z_]\w*\s*=", line)]
HEADER_LINES = [i for i, line in enumerate(LINES) if line.startswith("[")]
NAMES = sorted(set(re.findall(r'"([^"\n]*)"', TEXT)))
DEEP = 10_000
VALUES = [
    "nan",
    "+inf",
    "-inf",
    "1e400",
    "-1e400",
    "1" + "0" * 399,
    "-1",
    "0",
    "-0.0",
    "1e-320",
    "true",
    '""',
    '"x"',
    "[]",
    "{}",
    "[1, 2]",
    "[-1e400, 1e400]",
    "[nan, 1.0]",
    '["nope"]',
    '["left_elbow_pitch", "left_elbow_pitch"]',
    "1979-05-27",
    "{ position = [1e400, 0.0, 0.0] }",
    "{ position = [0.0, 0.0, 0.0], quaternion = [0.0, 0.0, 0.0, 0.0] }",
    "[" * DEEP + "]" * DEEP,
    "{ a = " * 200 + "1" + " }" * 200,
]
NEW_NAMES = ["nope", "", "left_elbow", "right_wrist_pitch", "é 漢字", "x" * 10_000, "a\\u0000b"]
WORDS = ["left", "right", "middle", "arms", "groups", "tensions", "table1", "body_image"]


@st.composite
def damaged(draw) -> bytes:
    lines = list(LINES)
    how = draw(
        st.sampled_from(
            [
                "delete line",
                "duplicate line",
                "value",
                "value",
                "value",
                "name",
                "name",
                "header",
                "duplicate table",
                "append",
                "truncate",
                "flip",
                "encoding",
            ]
        )
    )
    if how == "delete line":
        del lines[draw(st.integers(0, len(lines) - 1))]
    elif how == "duplicate line":
        i = draw(st.sampled_from(KEY_LINES + HEADER_LINES))
        lines.insert(draw(st.integers(0, len(lines))), lines[i])
    elif how == "value":
        i = draw(st.sampled_from(KEY_LINES))
        key = lines[i].split("=", 1)[0]
        value = draw(st.sampled_from(VALUES))
        # A multi-line array loses its first line only: what follows is left dangling.
        lines[i] = f"{key}= {value}\n"
    elif how == "name":
        old = draw(st.sampled_from(NAMES))
        new = draw(st.one_of(st.sampled_from(NEW_NAMES), st.sampled_from(NAMES)))
        text = "".join(lines)
        count = text.count(f'"{old}"')
        nth = draw(st.integers(0, max(0, count - 1)))
        parts = text.split(f'"{old}"')
        if draw(st.booleans()):  # every time the name appears
            text = f'"{new}"'.join(parts)
        else:
            text = (
                f'"{old}"'.join(parts[: nth + 1]) + f'"{new}"' + f'"{old}"'.join(parts[nth + 1 :])
            )
        lines = text.splitlines(keepends=True)
    elif how == "header":
        i = draw(st.sampled_from(HEADER_LINES))
        header = lines[i]
        word = draw(st.sampled_from([w for w in WORDS if w in header] or WORDS))
        new = draw(st.sampled_from([*WORDS, "", "a.b", "[x]"]))
        lines[i] = header.replace(word, new, 1) if draw(st.booleans()) else "[" + header
    elif how == "duplicate table":
        start = draw(st.sampled_from(HEADER_LINES))
        end = next((j for j in HEADER_LINES if j > start), len(lines))
        lines += ["\n", *lines[start:end]]
    elif how == "append":
        lines.append(
            draw(
                st.sampled_from(
                    [
                        "\n[extra]\nx = 1\n",
                        "\nunknown = 1\n",
                        "\n[arms.left]\njoints = []\n",
                        "\n[body_image.domain_deg]\nnope = [0.0, 1.0]\n",
                        "\n[table1.target]\nposition = [nan, 0.0, 0.0]\n",
                        f"\n[extra]\nx = {'[' * DEEP}{']' * DEEP}\n",
                        "\n[" + ".".join(["a"] * DEEP) + "]\n",
                        "\n" + "x" * 100_000 + "\n",
                    ]
                )
            )
        )
    data = "".join(lines).encode()
    if how == "truncate":
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif how == "flip":
        buf = bytearray(data)
        for _ in range(draw(st.integers(1, 6))):
            # Mostly within ASCII (the text stays UTF-8: the TOML reader sees the damage).
            buf[draw(st.integers(0, len(buf) - 1))] ^= draw(st.integers(1, 127 if _ else 255))
        data = bytes(buf)
    elif how == "encoding":
        form = draw(st.sampled_from(["bom", "utf-16", "nul", "latin-1", "bom twice"]))
        text = data.decode()
        data = {
            "bom": b"\xef\xbb\xbf" + data,
            "bom twice": b"\xef\xbb\xbf\xef\xbb\xbf" + data,
            "utf-16": text.encode("utf-16"),
            "nul": data.replace(b"\n", b"\n\x00", 1),
            "latin-1": data.replace(b"kengoro", "kengorö".encode("latin-1"), 1),
        }[form]
    return data


def _finite(node) -> None:
    if isinstance(node, dict):
        for value in node.values():
            _finite(value)
    elif isinstance(node, list):
        for value in node:
            _finite(value)
    elif isinstance(node, float):
        assert math.isfinite(node), node


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = ram_folder(tmp_path_factory, "bodyimage-robot-fuzz-")
    for name in ("kengoro.xml", "scene.xml"):
        shutil.copy(SOURCE.parent / name, root / name)
    try:
        with pytest.MonkeyPatch.context() as mp:
            fast_invocations(mp)
            yield root
    finally:  # also when the setup fails
        shutil.rmtree(root, ignore_errors=True)


def test_the_pristine_copy_is_read(folder):
    path = folder / "pristine.toml"
    path.write_text(TEXT)
    result = runner.invoke(app, ["--robot", str(path), "model", "info", "--json"])
    assert outcome(result) is None
    assert json.loads(result.stdout)["robot"]["description"] == str(path)
    path.unlink()


def test_a_damaged_robot_file_is_read_or_refused_naming_it(folder):
    ran = 0
    path = folder / "robot.toml"

    @settings(
        max_examples=ROBOT_FILE_CASES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(data=damaged())
    def one(data):
        nonlocal ran
        ran += 1
        path.write_bytes(data)
        result = runner.invoke(app, ["--robot", str(path), "model", "info", "--json"])
        line = outcome(result)
        if line is None:
            _finite(json_loads(result.stdout))  # standard JSON, every number finite
        else:
            assert str(path) in line, line
        assert sorted(p.name for p in folder.iterdir()) == [
            "kengoro.xml",
            "robot.toml",
            "scene.xml",
        ]

    one()
    assert ran >= ROBOT_FILE_CASES
