"""Suite-wide rules.

A skipped test is not a passing test: a skip (or an xfail) almost always hides
a missing install step, so any skip turns the whole run red.
"""

from __future__ import annotations

import pytest


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    skipped = reporter.stats.get("skipped", []) + reporter.stats.get("xfailed", [])
    if skipped:
        reporter.write_line(
            f"FAILED: {len(skipped)} test(s) skipped or xfailed; CI runs every test "
            "(install what they need instead)",
            red=True,
        )
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
