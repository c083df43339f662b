"""studies/claims_table.py: the README's claims table built from a sweep's summary.json, and
the marked block of a file replaced by it (and refused where the markers are missing)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"
sys.path.insert(0, str(STUDIES))
from claims_table import END, START, load, replace_between_markers, rows, table  # noqa: E402


def _median(median, low, high, n=3):
    return {"median": median, "low": low, "high": high, "n": n}


def _paired(median, low, high, p, pairs=3):
    return {"pairs": pairs, "median_difference": median, "low": low, "high": high, "p_value": p}


def _share(lost, robots, low, high):
    return {"robots": robots, "lost": lost, "share": lost / robots, "low": low, "high": high}


def _cell(learned_hand, teacher=None):
    """One condition × severity of a summary, as ``bodyimage sweep`` writes it (3 robots)."""
    return {
        "robots": 3,
        "failed": 0,
        "lost_before": _share(1, 3, 0.06, 0.79),
        "lost_after": _share(0, 3, 0.0, 0.56),
        "lost_in_setup": 0,
        "geometric_hand_error_mm": _median(24.88, 22.87, 30.19),
        "learned_hand_error_mm": _median(*learned_hand),
        "geometric_joint_error_deg": _median(3.554, 3.1, 3.88),
        "learned_joint_error_deg": _median(3.111, 2.658, 3.437),
        "after_tracking_rms_deg": _median(0.606, 0.531, 0.773),
        "calibration_error_deg_rms": _median(3.2, 2.9, 3.6),
        "teacher_hand_error_mm": teacher,
        "learned_over_teacher_hand_error": None,
        "geometric_joint_error_moving_hand_deg": _median(1.65, 1.44, 1.86),
        "geometric_joint_error_null_space_deg": _median(2.44, 2.25, 2.64),
        "learned_joint_error_moving_hand_deg": _median(0.583, 0.511, 0.626),
        "learned_joint_error_null_space_deg": _median(2.705, 2.485, 3.085),
        "learning_effect": {
            "hand_error_mm": _paired(-21.907, -26.485, -19.212, 1.9e-6),
            "joint_error_deg": _paired(-0.427, -0.538, -0.28, 9.5e-6),
            "joint_error_moving_hand_deg": _paired(-0.969, -1.223, -0.844, 1.9e-6),
            "joint_error_null_space_deg": _paired(0.415, 0.174, 0.554, 9.5e-6),
        },
    }


@pytest.fixture
def summary_path(tmp_path):
    summary = {
        "schema": "bodyimage.sweep/1",
        "reference": "paper",
        "conditions": {
            "paper": {"1": _cell((3.762, 3.332, 4.124))},
            "camera-relative": {
                "1": _cell((23.9, 21.7, 27.6), teacher=_median(2.42, 2.3, 2.56)),
            },
        },
        "paired": {
            "camera-relative - paper": {
                "1": {
                    "learned_hand_error_mm": _paired(13.6, 11.7, 17.4, 0.1327),
                    "learned_joint_error_deg": _paired(-0.077, -0.14, 0.05, None),
                }
            }
        },
    }
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary))
    return path


def test_rows_from_a_summary(summary_path):
    by_figure = {row[0]: row[1:] for row in rows(load(summary_path))}
    hand = next(v for k, v in by_figure.items() if k.startswith("hand error, median"))
    assert hand == [
        "24.9 mm (22.9–30.2)",
        "3.76 mm (3.33–4.12)",
        "−21.9 mm (−26.5 to −19.2), p = 2e-6",
        "3",
    ]
    null = next(v for k, v in by_figure.items() if "null space" in k)
    assert null[2] == "+0.41° (+0.17 to +0.55), p = 1e-5"
    lost = next(v for k, v in by_figure.items() if k.startswith("robots that lost the wheel"))
    assert lost[:2] == ["1 of 3 (6–79 %)", "0 of 3 (0–56 %)"]
    # The reference has no teacher error: no row for it (the other condition's is not shown).
    assert not any("the teacher's own" in k for k in by_figure)
    other = next(v for k, v in by_figure.items() if k.startswith("`camera-relative`"))
    paired = "+13.6 mm (+11.7 to +17.4) against `paper`, p = 0.13"
    assert other == ["—", "23.9 mm (21.7–27.6)", paired, "3"]
    # A paired figure without a test (p None) is shown without a p.
    untested = by_figure["…learned joint error, RMS, median"][2]
    assert untested == "−0.08° (−0.14 to +0.05) against `paper`"


def test_table_is_markdown(summary_path):
    lines = table(load(summary_path)).splitlines()
    assert lines[0].startswith("| figure | geometric body image | learned body image |")
    assert lines[1] == "|---|---|---|---|---|"
    assert all(line.startswith("| ") and line.endswith(" |") for line in lines[2:])
    assert all(line.count(" | ") == 4 for line in lines[2:])


def test_marked_block_is_replaced_and_the_rest_kept():
    text = f"# Title\n\nbefore\n\n{START}\nold table\n{END}\n\nafter\n"
    new = replace_between_markers(text, "| new |\n")
    assert new == f"# Title\n\nbefore\n\n{START}\n| new |\n{END}\n\nafter\n"
    assert replace_between_markers(new, "| new |") == new  # rerunning changes nothing


@pytest.mark.parametrize(
    "text",
    ["# a README without markers\n", f"{START}\nonly the start\n", f"{END}\nx\n{START}\n"],
)
def test_missing_or_misplaced_markers_are_an_error(text):
    with pytest.raises(ValueError, match="claims-table"):
        replace_between_markers(text, "| new |", "README.md")


def test_the_command_writes_the_file_or_refuses(summary_path, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{START}\n{END}\noutro\n")
    script = [sys.executable, str(STUDIES / "claims_table.py"), str(summary_path)]
    done = subprocess.run([*script, "--write", str(readme)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    written = readme.read_text()
    assert written.startswith(f"intro\n{START}\n| figure |") and written.endswith(f"{END}\noutro\n")
    assert "3.76 mm (3.33–4.12)" in written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "summary.json"]

    readme.write_text("no markers here\n")
    done = subprocess.run([*script, "--write", str(readme)], capture_output=True, text=True)
    assert done.returncode != 0 and "claims-table:start" in done.stderr
    assert readme.read_text() == "no markers here\n"


def test_a_second_marked_block_is_replaced_by_its_name_alone():
    from claims_table import markers

    start, end = markers("grasp-table")
    text = f"{START}\nfirst\n{END}\n{start}\nsecond\n{end}\n"
    new = replace_between_markers(text, "| 8 N |", name="grasp-table")
    assert new == f"{START}\nfirst\n{END}\n{start}\n| 8 N |\n{end}\n"
    with pytest.raises(ValueError, match="grasp-table:start"):
        replace_between_markers(f"{START}\n{END}\n", "x", name="grasp-table")
