"""The shared result types of the solvers.

Bad input (NaN, wrong shapes, zero-length bearings; checked by
:mod:`aerial_ldp._validate`) raises
:class:`aerial_ldp.errors.InputError` (a ``ValueError``) naming the argument.
A degenerate *configuration* is not an error: the solver returns an empty
result whose ``reason`` says why (PoseLib's habit: zero solutions, nothing
thrown; scikit-image's: a falsy result carrying a message).
"""

from __future__ import annotations

__all__ = ["Solutions", "NoSolution"]


class Solutions(list):
    """A list of solutions (poses or centres) with a ``reason`` when it is empty.

    ``warnings`` lists conditions met by the input that make the solutions less
    trustworthy without invalidating them (e.g. the centre near the danger
    cylinder of the control triangle, where two solutions merge).
    """

    def __init__(self, items=(), reason: str | None = None, warnings=()):
        super().__init__(items)
        if not self and reason is None:
            reason = "no real solution with positive depths"
        self.reason = reason
        self.warnings = list(warnings)

    def __repr__(self) -> str:
        extra = f", reason={self.reason!r}" if self.reason else ""
        return f"Solutions({list.__repr__(self)}{extra})"


class NoSolution:
    """Falsy, empty result of a single-answer solver (``dlt``, ``p4p_planar``)."""

    __slots__ = ("reason",)

    def __init__(self, reason: str):
        self.reason = reason

    def __bool__(self) -> bool:
        return False

    def __len__(self) -> int:
        return 0

    def __iter__(self):
        return iter(())

    def __repr__(self) -> str:
        return f"NoSolution({self.reason!r})"
