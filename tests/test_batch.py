"""core.batch without Blender: worker processes, one bad input fails only itself (an exception or
a dead process), skipped results pass through, progress lines and the summary."""

import io
import os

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
    assert batch.counts(results) == {"done": 1, "skipped": 1, "failed": 1}


def test_hashes(tmp_path):
    p = tmp_path / "a.bin"
    p.write_bytes(b"abc")
    assert batch.file_sha256(p) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    assert batch.settings_sha256({"a": 1, "b": [2]}) == batch.settings_sha256({"b": [2], "a": 1})
    assert batch.settings_sha256({"a": 1}) != batch.settings_sha256({"a": 2})
    with pytest.raises(BRDFSlicesError, match="missing.bin"):
        batch.file_sha256(tmp_path / "missing.bin")
