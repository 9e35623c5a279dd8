"""Ctrl-C during a batch: noted even when something swallows it, kept from the workers.

A terminal's Ctrl-C goes to the whole process group; the workers start with
SIGINT ignored (:func:`sigint_ignored`) and the client stops them in order.
The client notes every SIGINT (:func:`sigint_noted`), so the execution loop
stops at its next step even when the KeyboardInterrupt was raised inside a
garbage-collector callback, which Python prints and swallows.
"""

from __future__ import annotations

import contextlib
import signal
import sys

__all__ = ["Interrupt", "sigint_ignored", "sigint_noted"]


@contextlib.contextmanager
def sigint_ignored():
    """Start child processes with SIGINT ignored (they inherit it across exec).

    A terminal's Ctrl-C goes to the whole process group: the workers would
    each die with a traceback while the client stops them in order anyway.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class Interrupt:
    """Whether a Ctrl-C arrived during the batch (see :func:`sigint_noted`)."""

    requested = False


@contextlib.contextmanager
def sigint_noted(state: Interrupt):
    """Note every SIGINT in ``state`` as well as raising KeyboardInterrupt.

    A KeyboardInterrupt raised while a garbage-collector callback runs (Dask's
    distributed installs one) is printed and swallowed, and the batch would go
    on; the flag lets the loop stop at its next step, and the swallowed one is
    not printed as a traceback. An inherited SIG_IGN (a
    batch started in the background of a script) is left as it is.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        yield
        return

    def handler(signum, frame):
        state.requested = True
        raise KeyboardInterrupt

    hook = sys.unraisablehook

    def quiet_noted_interrupt(unraisable):
        # the swallowed Ctrl-C is in the flag; Python would print its traceback
        if state.requested and isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        hook(unraisable)

    signal.signal(signal.SIGINT, handler)
    sys.unraisablehook = quiet_noted_interrupt
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = hook
