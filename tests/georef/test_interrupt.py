"""A Ctrl-C that a garbage-collector callback swallows still stops the batch, quietly.

Run in a fresh interpreter: pytest installs its own unraisable hook, which would hide
what a user's terminal shows.
"""

import subprocess
import sys
import textwrap

_SCRIPT = textwrap.dedent("""
    import gc, signal, sys, time
    from aerial_ldp.georef.interrupt import Interrupt, sigint_noted

    state, fired, armed = Interrupt(), [], []

    def callback(phase, info):
        # what Dask's GCDiagnosis does: Python code that runs inside the collector; only
        # in the collection below, not an automatic one before the handler is installed
        if phase == "start" and armed and not fired:
            fired.append(True)
            signal.raise_signal(signal.SIGINT)  # to this thread, not any of the process's
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # bytecode boundaries, where the handler runs
                sum(range(100))

    class Noisy:
        def __del__(self):
            raise RuntimeError("a real error in a finaliser")

    # an interactive client's SIGINT: a suite started in the background of a shell
    # inherits SIG_IGN, which sigint_noted rightly leaves alone
    signal.signal(signal.SIGINT, signal.default_int_handler)
    handler, hook = signal.getsignal(signal.SIGINT), sys.unraisablehook
    gc.disable()  # no automatic collection: the one below is the callback's
    gc.callbacks.append(callback)
    with sigint_noted(state):
        armed.append(True)
        gc.collect()
        Noisy()
    gc.callbacks.remove(callback)
    restored = signal.getsignal(signal.SIGINT) is handler and sys.unraisablehook is hook
    print(f"fired={bool(fired)} requested={state.requested} restored={restored}")
""")


def test_a_ctrl_c_swallowed_by_a_gc_callback_is_noted_and_not_printed():
    p = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "fired=True requested=True restored=True", p.stdout + p.stderr
    assert "KeyboardInterrupt" not in p.stderr, p.stderr
    # any other error nobody could catch is still printed
    assert "a real error in a finaliser" in p.stderr, p.stderr
