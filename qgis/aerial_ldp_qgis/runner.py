"""Run the ``aerial-ldp`` command line in a child process for a Processing algorithm.

QGIS's Python is the system's; ``aerial_ldp`` lives in its own environment
(a virtualenv, pipx, conda), so the plugin never imports it. It starts the
installed executable and streams its stderr: ``--progress json`` events
(``aerial_ldp/cli/progress.py``) become ``feedback.setProgress`` and
messages, other lines are shown as they come. Cancelling stops the child's
whole process group (Dask workers included): SIGINT first, so the command
closes its cluster, then SIGKILL after a grace period. The batch engine
writes every file atomically, so a cancelled batch resumes where it stopped.
"""

from __future__ import annotations

import ctypes
import json
import os
import queue
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field

EXE_ENV = "AERIAL_LDP_EXE"
EXE_NAME = "aerial-ldp"
# QGIS's own Python and Qt settings must not leak into the command's interpreter
_SCRUB_ENV = ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "QGIS_PREFIX_PATH",
              "QGIS_PLUGINPATH", "QT_PLUGIN_PATH")
_PR_SET_PDEATHSIG = 1
POLL_S = 0.1
GRACE_S = 5.0


class RunError(Exception):
    """The command failed; ``str()`` is its own one-line error message."""


class Cancelled(Exception):
    """The user cancelled; the child process group was stopped."""


@dataclass
class RunResult:
    returncode: int
    stdout: str
    messages: list[str] = field(default_factory=list)
    items: list[dict] = field(default_factory=list)

    def error_line(self) -> str:
        """The command's one-line error (click prints ``Error: ...``), else its last message."""
        for line in reversed(self.messages):
            if line.startswith("Error:"):
                return line[len("Error:"):].strip()
        tail = [m for m in self.messages if m.strip()]
        return tail[-1].strip() if tail else f"{EXE_NAME} exited with status {self.returncode}"


def find_executable(setting: str | None = None) -> str:
    """The ``aerial-ldp`` to run: the plugin setting, then ``$AERIAL_LDP_EXE``, then PATH."""
    for where, value in (("the Processing setting 'aerial-ldp executable'", setting),
                         (f"${EXE_ENV}", os.environ.get(EXE_ENV))):
        if value:
            if not (os.path.isfile(value) and os.access(value, os.X_OK)):
                raise RunError(f"{where} = {value!r} is not an executable file")
            return value
    found = shutil.which(EXE_NAME)
    if not found:
        raise RunError(f"`{EXE_NAME}` was not found: install the aerial_ldp Python package, "
                       f"put it on PATH, set ${EXE_ENV}, or set the executable in "
                       "Processing > Options > Providers > aerial_ldp")
    return found


def child_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in _SCRUB_ENV}
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _child_signals():
    """A pre-exec hook: SIGINT at its default in the child, and (Linux) SIGINT when QGIS dies.

    Cancel stops the child with SIGINT (:func:`_stop`), so the child must not inherit an
    ignored SIGINT (a QGIS started in the background of a shell script ignores it, and
    Python keeps an inherited SIG_IGN). ``start_new_session`` keeps a terminal's Ctrl+C
    away from the child, so a killed ``qgis_process`` must be noticed through the
    parent-death signal. ``prctl`` is looked up here, in the parent: after the fork the
    hook must not import anything (another QGIS thread may hold the import lock).
    """
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        prctl = None
    sigint = int(signal.SIGINT)

    def hook():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if prctl is not None:
            prctl(_PR_SET_PDEATHSIG, sigint)

    return hook


def _pump(stream, tag: str, out: queue.Queue) -> None:
    for line in iter(stream.readline, ""):
        out.put((tag, line.rstrip("\n")))
    stream.close()
    out.put((tag, None))


def _stop(proc: subprocess.Popen) -> None:
    """Stop the child's process group: SIGINT, then SIGKILL after ``GRACE_S``."""
    if not hasattr(os, "killpg"):  # Windows: no process groups to signal
        proc.terminate()
        proc.wait()
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(GRACE_S)
        except subprocess.TimeoutExpired:
            pass
        # whatever is left of the group: the leader if it ignored SIGINT, or its workers
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def run(args: list[str], feedback, *, exe: str, on_item=None) -> RunResult:
    """Run ``exe *args``, stream its progress into ``feedback``; return its result.

    Parameters
    ----------
    args : list of str
        Arguments after the executable (subcommand first).
    feedback : QgsProcessingFeedback or None
    exe : str
        The ``aerial-ldp`` executable (:func:`find_executable`).
    on_item : callable, optional
        Called with each ``item`` event (one finished frame) as it arrives.

    Raises
    ------
    RunError
        If the executable cannot be started.
    Cancelled
        If ``feedback.isCanceled()`` became true; the child was stopped.
    """
    cmd = [exe, *args]
    if feedback is not None:
        feedback.pushCommandInfo(" ".join(_quote(a) for a in cmd))
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                bufsize=1, env=child_env(), start_new_session=True,
                                preexec_fn=_child_signals())
    except OSError as error:
        raise RunError(f"cannot run `{exe}`: {error.strerror}") from error
    lines: queue.Queue = queue.Queue()
    pumps = [threading.Thread(target=_pump, args=(proc.stdout, "out", lines), daemon=True),
             threading.Thread(target=_pump, args=(proc.stderr, "err", lines), daemon=True)]
    for t in pumps:
        t.start()
    result = RunResult(0, "")
    stdout: list[str] = []
    open_streams = 2
    try:
        while open_streams:
            if feedback is not None and feedback.isCanceled():
                raise Cancelled()
            try:
                tag, line = lines.get(timeout=POLL_S)
            except queue.Empty:
                continue
            if line is None:
                open_streams -= 1
            elif tag == "out":
                stdout.append(line)
            else:
                event = _stderr_line(line, result, feedback)
                if event is not None and on_item is not None:
                    on_item(event)
    except BaseException as error:
        # never leave a batch running behind a cancelled or broken algorithm
        _stop(proc)
        if isinstance(error, Cancelled) and feedback is not None:
            feedback.reportError(f"cancelled: {EXE_NAME} (pid {proc.pid}) was stopped; "
                                 "a rerun into the same OUT resumes the batch", False)
        raise
    result.returncode = proc.wait()
    result.stdout = "\n".join(stdout)
    return result


def _stderr_line(line: str, result: RunResult, feedback) -> dict | None:
    """Show one stderr line; return it if it is an ``item`` event."""
    event = None
    if line.startswith("{"):
        try:
            event = json.loads(line)
        except ValueError:
            event = None
    if not isinstance(event, dict) or "event" not in event:
        result.messages.append(line)
        # a failed command's "Error: ..." line becomes the algorithm's exception instead
        if feedback is not None and line.strip() and not line.startswith("Error:"):
            feedback.pushConsoleInfo(line)
        return None
    total, done = event.get("total"), event.get("done")
    if feedback is not None and total:
        feedback.setProgress(100.0 * float(done or 0) / float(total))
    if event["event"] == "item":
        result.items.append(event)
        if feedback is not None:
            feedback.pushInfo(f"{event.get('item')}: {event.get('status')} "
                              f"({done}/{total})")
        return event
    return None


def _quote(arg: str) -> str:
    return arg if arg and all(c.isalnum() or c in "-_./:=+,@" for c in arg) else repr(arg)
