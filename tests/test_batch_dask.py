"""core.distributed: the batch of core.batch on a Dask LocalCluster of 2 worker processes (no
Blender): same results and order as worker processes, failures stay alone (an exception, a
worker that dies), the workers get Blender's folders from the environment."""

import io
import os

import pytest

pytest.importorskip("distributed")

from brdf_slices.core import batch  # noqa: E402
from brdf_slices.core.distributed import run_tasks_dask  # noqa: E402
from test_batch import toy_worker  # noqa: E402


def test_local_cluster_runs_the_batch_and_failures_stay_alone():
    tasks = [batch.Task(f"k{i}", f"t{i}", item) for i, item in
             enumerate([("ok", 1), ("bad", "x.exr"), ("ok", 2), ("bug", "y"), ("crash", 0), ("ok", 3)])]
    skipped = [batch.Result("s0", "old", batch.SKIPPED, reason="unchanged")]
    out = io.StringIO()
    results = run_tasks_dask(tasks, toy_worker, scheduler="local", n_workers=2, skipped=skipped,
                             progress=batch.Progress(7, stream=out))
    assert [r.key for r in results] == ["s0", "k0", "k1", "k2", "k3", "k4", "k5"]
    by = {r.label: r for r in results}
    assert [by[t].status for t in ("old", "t0", "t1", "t2", "t3", "t4", "t5")] == \
        ["skipped", "done", "failed", "done", "failed", "failed", "done"]
    assert by["t1"].reason == "x.exr: broken header" and by["t3"].reason == "ValueError: no y"
    assert "KilledWorker" in by["t4"].reason, by["t4"].reason
    assert [by[t].value["twice"] for t in ("t0", "t2", "t5")] == [2, 4, 6]
    assert len({by[t].value["pid"] for t in ("t0", "t2", "t5")} | {os.getpid()}) >= 2
    env = [os.environ.get(k) for k in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR")]
    assert all(env) and all(by[t].value["env"] == env for t in ("t0", "t2", "t5"))
    assert "7/7" in out.getvalue().splitlines()[-1]
