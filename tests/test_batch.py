"""core.batch without Blender: worker processes, one bad input fails only itself (an exception or
a dead process), skipped results pass through, progress lines and the summary."""

import io
import os
import signal
import subprocess
import sys
import time

import pytest

from brdf_slices.core import batch
from brdf_slices.core.errors import BRDFSlicesError


def toy_worker(payload):
    """Top-level, so spawned worker processes can import it (this module is on their sys.path)."""
    kind, value = payload
    if kind == "bad":
        raise BRDFSlicesError("broken header", value)
    if kind == "bug":
        raise ValueError(f"no {value}")
    if kind == "crash":
        os._exit(3)  # the process dies without a word
    if kind == "full":
        raise batch.FatalError("cannot write into the library folder (No space left on device)", value)
    if kind == "slow":
        time.sleep(value)
    if kind == "orphan":  # note our pid, then outlive the parent if nothing ends us
        with open(value, "w") as f:
            f.write(str(os.getpid()))
        time.sleep(60)
    return {"twice": value * 2, "pid": os.getpid(),
            "env": [os.environ.get(k) for k in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR")]}


def _tasks(*items):
    return [batch.Task(f"k{i}", f"t{i}", item) for i, item in enumerate(items)]


def test_processes_run_every_task_and_failures_stay_alone():
    tasks = _tasks(("ok", 1), ("bad", "x.exr"), ("ok", 2), ("bug", "y"), ("crash", 0), ("ok", 3))
    skipped = [batch.Result("s0", "old", batch.SKIPPED, reason="unchanged")]
    out = io.StringIO()
    results = batch.run_tasks(tasks, toy_worker, jobs=2, skipped=skipped, progress=batch.Progress(7, stream=out))
    assert [r.key for r in results] == ["s0", "k0", "k1", "k2", "k3", "k4", "k5"]
    status = {r.label: r.status for r in results}
    assert status == {"old": "skipped", "t0": "done", "t1": "failed", "t2": "done", "t3": "failed",
                      "t4": "failed", "t5": "done"}
    by = {r.label: r for r in results}
    assert [by[t].value["twice"] for t in ("t0", "t2", "t5")] == [2, 4, 6]
    assert by["t1"].reason == "x.exr: broken header"
    assert by["t3"].reason == "ValueError: no y"
    assert by["t4"].reason == batch.DIED
    assert all(by[t].value["pid"] != os.getpid() for t in ("t0", "t2", "t5"))
    env = [os.environ.get(k) for k in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR")]
    assert all(env) and by["t0"].value["env"] == env  # Blender's folders reach the workers
    lines = out.getvalue().splitlines()
    assert len(lines) == 7 and lines[-1].startswith("batch [") and "7/7" in lines[-1]
    assert "done 3  skipped 1  failed 3" in lines[-1]


def test_in_process_gives_the_same_results():
    tasks = _tasks(("ok", 5), ("bad", "z.csv"))
    results = batch.run_tasks(tasks, toy_worker, in_process=True)
    assert [(r.status, r.reason) for r in results] == [("done", ""), ("failed", "z.csv: broken header")]
    assert results[0].value["pid"] == os.getpid()


def test_summary_lists_failures_with_reasons_and_skips():
    results = [batch.Result("a", "fabric", batch.DONE), batch.Result("b", "satin", batch.SKIPPED, reason="unchanged"),
               batch.Result("c", "junk", batch.FAILED, reason="junk.bin: truncated")]
    text = batch.summary(results, title="library", seconds=2.0)
    assert text.splitlines() == ["library: 3 inputs: 1 done, 1 skipped, 1 failed in 2.0 s",
                                 "  failed  junk: junk.bin: truncated", "  skipped satin: unchanged"]
    assert batch.counts(results) == {"done": 1, "skipped": 1, "failed": 1, "cancelled": 0}
    results.append(batch.Result("d", "later", batch.CANCELLED, reason=batch.NOT_RUN))
    assert batch.summary(results).splitlines()[0] == \
        "batch: 4 inputs: 1 done, 1 skipped, 1 failed, 1 not run (interrupted)"


def test_hashes(tmp_path):
    p = tmp_path / "a.bin"
    p.write_bytes(b"abc")
    assert batch.file_sha256(p) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    assert batch.settings_sha256({"a": 1, "b": [2]}) == batch.settings_sha256({"b": [2], "a": 1})
    assert batch.settings_sha256({"a": 1}) != batch.settings_sha256({"a": 2})
    with pytest.raises(BRDFSlicesError, match="missing.bin"):
        batch.file_sha256(tmp_path / "missing.bin")


class Stop:
    """A stop request that comes after ``after`` results (like core.cancel.Interrupts on Ctrl-C)."""

    def __init__(self, after):
        self.after, self.seen, self.requested = after, 0, None

    def request(self, reason):
        self.requested = reason

    def count(self, result):
        self.seen += 1
        if self.seen >= self.after:
            self.requested = "SIGINT"


def test_each_result_is_handed_over_as_it_finishes_and_a_stop_ends_the_workers():
    tasks = _tasks(("ok", 1), ("slow", 0.2), ("slow", 30), ("slow", 30), ("ok", 5))
    seen, stop = [], Stop(after=2)

    def on_result(r):
        seen.append(r.label)
        stop.count(r)

    start = time.monotonic()
    results = batch.run_tasks(tasks, toy_worker, jobs=2, on_result=on_result, stop=stop)
    assert time.monotonic() - start < 20  # the 30 s tasks were ended, not waited for
    assert sorted(seen) == ["t0", "t1"]
    assert [r.status for r in results] == ["done", "done", "cancelled", "cancelled", "cancelled"]
    assert results[2].reason == batch.NOT_RUN
    # in-process: the stop is looked at between tasks
    stop = Stop(after=1)
    results = batch.run_tasks(_tasks(("ok", 1), ("ok", 2)), toy_worker, in_process=True, on_result=stop.count,
                              stop=stop)
    assert [r.status for r in results] == ["done", "cancelled"]


def test_a_fatal_error_ends_the_run_and_reaches_the_caller():
    recorded = []
    with pytest.raises(batch.FatalError, match="No space left on device") as error:
        batch.run_tasks(_tasks(("ok", 1), ("full", "/lib"), ("slow", 30), ("slow", 30)), toy_worker, jobs=2,
                        on_result=lambda r: recorded.append(r.label))
    assert str(error.value).startswith("/lib: ") and set(recorded) <= {"t0"}  # t0 may finish first
    with pytest.raises(batch.FatalError):
        batch.run_tasks(_tasks(("full", "/lib"), ("ok", 1)), toy_worker, in_process=True)


def test_an_error_of_on_result_ends_the_workers_and_propagates():
    def on_result(r):
        raise batch.FatalError("cannot write the manifest", "/lib/m.json")

    start = time.monotonic()
    with pytest.raises(batch.FatalError, match="manifest"):
        batch.run_tasks(_tasks(("ok", 1), ("slow", 30), ("slow", 30)), toy_worker, jobs=2, on_result=on_result)
    assert time.monotonic() - start < 20


PARENT = """
import sys
sys.path.insert(0, sys.argv[2])
from brdf_slices.core import batch
from test_batch import toy_worker
if __name__ == "__main__":
    batch.run_tasks([batch.Task("k", "t", ("orphan", sys.argv[1]))], toy_worker, jobs=1)
"""


def test_workers_die_with_a_killed_parent(tmp_path):
    """SIGKILL of the process that runs the batch takes its workers with it, so no worker of a
    crashed run goes on writing while the next run starts."""
    note = tmp_path / "pid"
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script), str(note), os.path.dirname(__file__)])
    try:
        end = time.monotonic() + 60
        while not (note.exists() and note.read_text()) and time.monotonic() < end:
            time.sleep(0.05)
        worker = int(note.read_text())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        end = time.monotonic() + 5
        while time.monotonic() < end:
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            os.kill(worker, signal.SIGKILL)
            raise AssertionError("the worker outlived its killed parent")
    finally:
        parent.kill()
