"""`bodyimage learn` never overwrites a run by accident."""

from __future__ import annotations

from typer.testing import CliRunner

from bodyimage.cli import app

runner = CliRunner()


def test_learn_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "learning_state.json").write_text("{}")
    result = runner.invoke(app, ["learn", "-o", str(tmp_path)])
    assert result.exit_code == 2
    said = " ".join(result.output.split())  # rich wraps long lines
    assert "is not empty" in said and "--overwrite" in said
    assert (tmp_path / "learning_state.json").read_text() == "{}"


def test_resume_and_overwrite_exclude_each_other(tmp_path):
    result = runner.invoke(app, ["learn", "-o", str(tmp_path), "--resume", "--overwrite"])
    assert result.exit_code == 2 and "contradict" in result.output


def test_overwrite_passes_the_check_and_keeps_the_old_run_until_the_settings_are_valid(tmp_path):
    (tmp_path / "learning_state.json").write_text("{}")
    # A bad severity stops the run after the folder check: the old checkpoint is still there.
    result = runner.invoke(app, ["learn", "-o", str(tmp_path), "--overwrite", "--severity", "9"])
    assert result.exit_code == 2 and "Severity must be between 0" in " ".join(result.output.split())
    assert (tmp_path / "learning_state.json").exists()


def test_corrupt_frames_and_frames_are_checked_by_the_options(tmp_path):
    for option, value in (("--corrupt-frames", "1.5"), ("--corrupt-frames", "-0.1"),
                          ("--frames", "0"), ("--frames", "5")):  # fmt: skip
        result = runner.invoke(app, ["learn", "-o", str(tmp_path / "run"), option, value])
        assert result.exit_code == 2, (option, value)
        assert option in " ".join(result.output.split())
    assert not (tmp_path / "run").exists()


def test_an_unknown_network_type_is_refused_by_name_before_anything_is_made(tmp_path):
    out = tmp_path / "new"
    for command in (["learn", "-o", str(out)], ["sweep", "--seeds", "0", "-o", str(out)]):
        result = runner.invoke(app, [*command, "--network", "transformer"])
        said = " ".join(result.output.split())
        assert result.exit_code == 2, said
        assert "'transformer'" in said and "one-hidden-layer, two-hidden-layers" in said
        assert not out.exists()


def test_a_long_unknown_name_is_quoted_cut_short(tmp_path):
    from bodyimage.exceptions import NAME_CHARS

    result = runner.invoke(app, ["sweep", "-c", "x" * 5000, "-o", str(tmp_path / "s")])
    said = " ".join(result.output.split())
    assert result.exit_code == 2 and "Unknown condition" in said
    assert "x" * (NAME_CHARS + 1) not in said and len(said) < 400, len(said)


def test_an_unknown_procedure_is_refused_before_anything_is_made(tmp_path):
    out = tmp_path / "new"
    result = runner.invoke(app, ["learn", "-o", str(out), "--procedure", "fast"])
    assert result.exit_code == 2
    assert "--procedure must be paper or coupled; got 'fast'" in " ".join(result.output.split())
    assert not out.exists()
