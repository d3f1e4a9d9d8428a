"""Run folders shared by the SB3 path (`multirotor_gym.training.train`) and the RLlib path
(`multirotor_gym.distributed.runs`), and by Tune's sweep folders:

* `refuse_unless_free`: a new run needs a folder that is absent or empty (or, with
  ``overwrite``, one that can be moved aside); otherwise a `RunFolderError`;
* `move_aside`: the old folder renamed whole to ``<folder>.old-<date>-<time>``;
* `stop_on_signals`: SIGINT and SIGTERM ask training to stop and save, a second one aborts;
* `RunStatus`: writes ``status.json`` while training and at its end, and ``train_time.txt``
  (`multirotor_gym.training.train.read_status` and ``read_train_time`` read them);
* `one_line`: an exception's text on one line, for the one-line error messages.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from multirotor_gym.training.config import ConfigError, atomic_write_text

#: A run's state file (`RunStatus`).
STATUS_FILE = "status.json"
#: A run's training time, ``<seconds> s for <steps> steps`` (`RunStatus.ended`).
TRAIN_TIME_FILE = "train_time.txt"


class RunFolderError(ConfigError):
    """A run folder that cannot be used as asked (missing, already holding a run,
    or with a file that is missing or unreadable); the message names the folder
    or file and what is wrong."""


def one_line(exc: BaseException) -> str:
    """The text of ``exc`` with its whitespace runs (newlines included) made single
    spaces; its type's name when it has no text."""
    return " ".join(str(exc).split()) or type(exc).__name__


def refuse_unless_free(out: Path, overwrite: bool) -> None:
    """A `RunFolderError` unless ``out`` is absent or an empty folder, or, with
    ``overwrite``, a folder that `move_aside` can rename (not the current directory
    nor a folder above it). Touches nothing."""
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"{out}: exists and is not a folder")
    if not out.is_dir():
        return
    held = sorted(p.name for p in out.iterdir())
    if not held:
        return
    if not overwrite:
        shown = ", ".join(held[:4]) + (", ..." if len(held) > 4 else "")
        raise RunFolderError(
            f"{out} already holds a run ({shown}): add --resume to continue it, --overwrite to move it "
            "aside and start over, or choose another --output"
        )
    cwd = Path.cwd().resolve()
    if out.resolve() == cwd or out.resolve() in cwd.parents:
        raise RunFolderError(f"{out}: cannot move aside the folder that holds the current directory")


def move_aside(out: Path) -> Path | None:
    """Rename a non-empty ``out`` to ``<out>.old-<date>-<time>[-k]``; returns the new name
    (None when ``out`` is absent or empty and nothing was moved)."""
    if not out.is_dir() or not any(out.iterdir()):
        return None
    stamp = time.strftime("%Y%m%d-%H%M%S")
    target, k = out.with_name(f"{out.name}.old-{stamp}"), 1
    while target.exists():
        k += 1
        target = out.with_name(f"{out.name}.old-{stamp}-{k}")
    os.rename(out, target)
    return target


@contextlib.contextmanager
def stop_on_signals(stop):
    """While active, SIGINT and SIGTERM set ``stop.signal`` (training then ends at
    the next step and is saved); a second signal raises KeyboardInterrupt. Only
    the main thread can handle signals: elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if stop.signal is not None:
            raise KeyboardInterrupt
        stop.signal = signal.Signals(signum).name
        print(
            f"\n{stop.signal}: stopping training at the next step and saving the run "
            "(send it again to abort without saving)",
            file=sys.stderr,
            flush=True,
        )

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(signum)
        previous[signum] = signal.SIG_DFL if old is None else old
        signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


class RunStatus:
    """Writes the ``status.json`` of the run folder ``out`` (atomically): ``{"state": ...,
    "steps": N, **fields, ..., "resume": resume_with}``, with ``fields`` (e.g.
    ``total_timesteps``) in every status, and at the end ``train_time.txt``."""

    def __init__(self, out: Path, resume_with: str, **fields):
        self.out, self.resume_with, self.fields = Path(out), resume_with, fields

    def write(self, state: str, steps: int, **fields) -> None:
        """A status ``state`` at ``steps`` with the run's fields, then ``fields``."""
        status = {"state": state, "steps": int(steps), **self.fields, **fields, "resume": self.resume_with}
        atomic_write_text(self.out / STATUS_FILE, json.dumps(status, indent=2) + "\n")

    def running(self, steps: int, seconds: float) -> None:
        """Status "running" from ``steps``, after ``seconds`` of training before (nothing saved yet)."""
        self.write("running", steps, train_seconds=round(seconds, 1), saved=False)

    def ended(self, steps: int, seconds: float, signal: str | None = None) -> None:
        """Once the model is saved at ``steps``: ``train_time.txt`` (``seconds`` in all) and
        "completed", or "interrupted" with the ``signal`` that stopped training."""
        atomic_write_text(self.out / TRAIN_TIME_FILE, f"{seconds:.1f} s for {steps} steps\n")
        state, extra = ("completed", {}) if signal is None else ("interrupted", {"signal": signal})
        self.write(state, steps, train_seconds=round(seconds, 1), saved=True, **extra)

    def failed(self, exc: BaseException, steps: int, seconds: float) -> None:
        """Training raised ``exc`` before it saved: "interrupted" for a KeyboardInterrupt
        (a second signal: aborted without saving), otherwise "failed" with the error."""
        interrupted = isinstance(exc, KeyboardInterrupt)
        self.write(
            "interrupted" if interrupted else "failed",
            steps,
            train_seconds=round(seconds, 1),
            saved=False,
            error="aborted without saving" if interrupted else f"{type(exc).__name__}: {one_line(exc)}",
        )
