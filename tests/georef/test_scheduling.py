"""run_tasks against a scripted client: the states a future can be in when it is read."""

import distributed
import pytest

from aerial_ldp.errors import ClusterError
from aerial_ldp.georef.scheduling import TaskFailure, run_tasks


class _Future:
    def __init__(self, key, statuses, value=None, error=None):
        self.key = key
        self._statuses = list(statuses)  # what each read of the status gives; the last stays
        self.value, self.error = value, error

    @property
    def status(self):
        return self._statuses.pop(0) if len(self._statuses) > 1 else self._statuses[0]

    def done(self):
        return self._statuses[0] not in ("lost", "pending")

    def result(self, timeout=None):
        return self.value

    def exception(self, timeout=None):
        if timeout is None:  # Dask waits for a lost future to be computed again
            raise AssertionError("exception() without a timeout on a future not done")
        return self.error

    def release(self):
        pass


class _AsCompleted:
    """Hands every future over once (each finished once), an added one when it is done."""

    def __init__(self, futures):
        self.first, self.added = list(futures), []

    def next_batch(self, block=False):
        out = self.first + [f for f in self.added if f.done()]
        self.first, self.added = [], [f for f in self.added if not f.done()]
        return out

    def add(self, future):
        self.added.append(future)


class _Client:
    def __init__(self, futures, workers):
        self.futures, self.workers = futures, workers
        self.cancelled = []

    def map(self, fn, *args, key, pure, retries):
        return [self.futures[k.split("-")[1]] for k in key]

    def nthreads(self, callback_timeout=None):
        return {f"w{i}": 1 for i in range(self.workers)}

    def cancel(self, futures):
        self.cancelled += futures


@pytest.fixture
def scripted(monkeypatch):
    monkeypatch.setattr(distributed, "as_completed", _AsCompleted)


def _run(client, names, **kw):
    return dict(run_tasks(client, None, {n: (n,) for n in names}, poll=0.01, **kw))


def test_a_future_lost_after_it_finished_is_waited_for_not_read(scripted):
    # as_completed handed it over finished; its worker died before the client looked
    lost = _Future("a", ["lost", "finished"], value="A")
    client = _Client({"a": lost, "b": _Future("b", ["finished"], value="B")}, workers=1)
    assert _run(client, ["a", "b"]) == {"a": "A", "b": "B"}


def test_a_lost_future_with_no_worker_left_stops_with_a_cluster_error(scripted):
    client = _Client({"a": _Future("a", ["lost"]), "b": _Future("b", ["finished"], value="B")},
                     workers=0)
    seen = {}
    with pytest.raises(ClusterError, match="no Dask worker left.*1 frames not done"):
        for name, result in run_tasks(client, None, {"a": ("a",), "b": ("b",)}, poll=0.01,
                                      worker_timeout=0.1, address="tcp://x:1"):
            seen[name] = result
    assert seen == {"b": "B"}
    assert [f.key for f in client.cancelled] == ["a"]


def test_failed_and_cancelled_tasks_are_failures_that_say_why(scripted):
    client = _Client({"a": _Future("a", ["error"], error=ValueError("bad frame")),
                      "b": _Future("b", ["cancelled"]),
                      "c": _Future("c", ["error"], error=None)}, workers=1)
    out = _run(client, ["a", "b", "c"], fetch_timeout=0.5)
    assert all(isinstance(r, TaskFailure) for r in out.values())
    assert str(out["a"]) == "ValueError: bad frame"
    assert str(out["b"]) == "CancelledError: task b was cancelled on the scheduler"
    # its error not fetched in time (the scheduler's reply lost): a failure all the same
    assert str(out["c"]) == ("RuntimeError: task c failed; its error could not be fetched "
                             "within 0.5 s")
