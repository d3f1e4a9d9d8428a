"""What the command-line tests check of a user error (shared by test_cli and test_distributed)."""


def one_error_line(capsys, prog: str) -> str:
    """The single line a user error writes to stderr (no usage block, no traceback)."""
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), captured.err
    assert "Traceback" not in captured.err and not captured.out, captured
    return lines[0]
