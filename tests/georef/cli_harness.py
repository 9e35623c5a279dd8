"""``aerial-ldp georef`` with the test correlator: in this process (CliRunner) or a subprocess.

The CLI has no option for the correlator (a real one needs rendered frames),
so the default ``matcher`` of :class:`aerial_ldp.georef.GeorefOptions` is
swapped for one of ``tests/georef/scene.py``'s. A subprocess runs ``python -m <this module> MATCHER
georef ...``; Dask workers receive the matcher's ``module:function`` inside
the context and import it themselves (``PYTHONPATH`` is the repo).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# the module's importable name, also when run as ``python -m``
_MODULE = __spec__.name if __name__ == "__main__" else __name__
_PKG = _MODULE.rpartition(".")[0]  # the tests package this file lives in
FAST = f"{_PKG}.scene:fake_match_frame"
SLOW = f"{_PKG}.scene:slow_match_frame"  # one second per frame
PACED = f"{_MODULE}:paced_match_frame"  # 0.4 s per frame
GATED = f"{_MODULE}:gated_match_frame"  # after the first frame, waits for the file $GATE_ENV
GATE_ENV = "AERIAL_LDP_TEST_GATE"


def paced_match_frame(frame_image, camera, prior, database, frame, *, options=None):
    """The fake correlator, 0.4 s per frame: long enough to kill a batch between frames."""
    import importlib

    scene = importlib.import_module(f"{_PKG}.scene")
    time.sleep(0.4)
    return scene.fake_match_frame(frame_image, camera, prior, database, frame, options=options)


def gated_match_frame(frame_image, camera, prior, database, frame, *, options=None):
    """The fake correlator, holding every frame after the first until the gate file exists.

    A test that needs a batch still running at some step (a second run reaching the
    lock, say) opens the gate when that step is done, however slow the host is.
    """
    import importlib

    scene = importlib.import_module(f"{_PKG}.scene")
    gate = Path(os.environ[GATE_ENV])
    started = gate.with_name(gate.name + ".started")
    if started.exists():
        deadline = time.time() + 300
        while not gate.exists() and time.time() < deadline:
            time.sleep(0.05)
    else:
        started.touch()
    return scene.fake_match_frame(frame_image, camera, prior, database, frame, options=options)


def use_matcher(spec: str, monkeypatch=None) -> None:
    """Make ``spec`` the default correlator of every batch started afterwards."""
    from aerial_ldp.georef import GeorefOptions as cls

    init = cls.__init__

    def wrapped(self, *args, **kwargs):
        kwargs.setdefault("matcher", spec)
        init(self, *args, **kwargs)

    if monkeypatch is None:
        cls.__init__ = wrapped
    else:
        monkeypatch.setattr(cls, "__init__", wrapped)


def invoke(args, monkeypatch, matcher: str = FAST):
    """``aerial-ldp ARGS`` in this process; returns click's ``Result``."""
    from click.testing import CliRunner

    from aerial_ldp.cli.main import cli

    use_matcher(matcher, monkeypatch)
    return CliRunner().invoke(cli, [str(a) for a in args])


def environment(**extra) -> dict:
    # PYTHONFAULTHANDLER: a SIGABRT prints every thread's stack (how a hung run is diagnosed)
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONFAULTHANDLER="1", **extra)
    env.pop("PYTEST_CURRENT_TEST", None)
    return env


def _as_from_a_terminal() -> None:
    # a command typed at a terminal starts with SIGINT at its default; a test run
    # started in the background of a script inherits SIG_IGN, which Python keeps
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(args, matcher: str = SLOW, cwd=REPO, env: dict | None = None,
          **kw) -> subprocess.Popen:
    """``aerial-ldp ARGS`` in a new session (its own process group), output piped.

    ``env``: extra environment variables (e.g. ``{GATE_ENV: path}`` for ``GATED``).
    """
    return subprocess.Popen([sys.executable, "-m", _MODULE, matcher, *map(str, args)],
                            cwd=cwd, env=environment(**(env or {})), start_new_session=True,
                            preexec_fn=_as_from_a_terminal, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def run(args, matcher: str = FAST, cwd=REPO, timeout: float = 180) -> subprocess.CompletedProcess:
    proc = popen(args, matcher, cwd)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, err = proc.communicate()
        raise AssertionError(f"`aerial-ldp {' '.join(map(str, args))}` hung; stderr:\n{err}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def georef_args(scene, out, *extra, frames=None) -> list[str]:
    frames = scene.frames if frames is None else frames
    return ["georef", *map(str, frames), "--landmarks", str(scene.landmarks),
            "--camera", str(scene.camera), "--nav", str(scene.nav), "--out", str(out),
            "--dem", str(scene.dem), "--no-progress", *map(str, extra)]


def wait_for(predicate, proc=None, timeout: float = 120.0, what: str = "") -> None:
    """Poll ``predicate`` until true; stop early if ``proc`` ended (the caller checks)."""
    deadline = time.time() + timeout
    while not predicate():
        if proc is not None and proc.poll() is not None:
            return
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def ok_results(out: Path) -> dict[str, bytes]:
    """The result JSONs with status ok in ``out/frames``, by frame name (their bytes)."""
    import json

    found = {}
    for p in sorted((Path(out) / "frames").glob("*.json")):
        try:
            data = p.read_bytes()
            if json.loads(data).get("status") == "ok":
                found[p.stem] = data
        except (OSError, ValueError):
            continue  # being replaced right now, or not ours
    return found


def error_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def main() -> None:
    use_matcher(sys.argv[1])
    from aerial_ldp.cli.main import cli

    cli(args=sys.argv[2:], prog_name="aerial-ldp")


if __name__ == "__main__":
    main()
