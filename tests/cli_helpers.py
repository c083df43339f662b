"""Shared checks of the CLI tests."""


def failed(result, *expected: str) -> str:
    """The one error line of a failed command, checked to contain ``expected``."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]
