"""Helpers of the bad-input suite: run the CLI in-process and check how it failed."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from dataclasses import dataclass

from uamflight.cli import main


@dataclass
class CliRun:
    code: int
    out: str
    err: str

    @property
    def last_err_line(self) -> str:
        lines = [ln for ln in self.err.splitlines() if ln.strip()]
        return lines[-1] if lines else ""


def run_cli(argv: Sequence[str]) -> CliRun:
    """`uamflight ARGV` in this process. Any exception other than SystemExit fails the calling test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code: object = main(list(argv))
        except SystemExit as exc:  # argparse errors, `raise SystemExit("message")`
            code = exc.code
            if isinstance(code, str):  # SystemExit("text"): Python prints it and exits 1
                print(code, file=err)
                code = 1
    assert isinstance(code, int), f"exit code {code!r} is not an int"
    return CliRun(code, out.getvalue(), err.getvalue())


def assert_clean_failure(run: CliRun, codes: tuple[int, ...] = (1, 2)) -> None:
    """Failed with a defined exit code and a message, never a traceback."""
    assert run.code in codes, f"exit {run.code}, stderr: {run.err[-500:]!r}"
    assert "Traceback" not in run.err and "Traceback" not in run.out, run.err[-2000:]
    assert run.last_err_line, "no error message on stderr"
