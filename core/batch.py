"""Batch runner for many independent inputs (issue 6): content hashes for incremental runs,
worker processes, a progress bar and a final summary.  Pure Python, no bpy.

A batch is a list of :class:`Task` (a key, a label and a picklable payload) and one top-level
``worker(payload) -> value`` function.  :func:`run_tasks` runs them in ``jobs`` worker processes
(``spawn``: each worker is a fresh interpreter, so a worker that imports bpy has a Blender of
its own) and returns one :class:`Result` per task, in task order:

* ``done``: the worker returned a value;
* ``failed``: the worker raised (the reason is the error message; :class:`BRDFSlicesError`
  messages as they are, other exceptions with their type), or its process died (the tasks of a
  broken pool are then run again, each alone in a process of its own, so only the task that
  kills its process fails);
* ``skipped``: decided by the caller before the run (unchanged input) and passed in.

One bad input fails only itself.  Worker processes inherit the environment (``TMPDIR``,
``BLENDER_USER_RESOURCES``, ...).  :mod:`core.distributed` runs the same tasks on Dask.
"""

import concurrent.futures as cf
import hashlib
import json
import multiprocessing
import sys
import time
from dataclasses import dataclass

from .errors import BRDFSlicesError

__all__ = ["DONE", "SKIPPED", "FAILED", "Task", "Result", "file_sha256", "settings_sha256", "call",
           "run_tasks", "Progress", "summary", "counts"]

DONE, SKIPPED, FAILED = "done", "skipped", "failed"


@dataclass
class Task:
    key: str        # unique id of the input (e.g. its absolute path)
    label: str      # short name for the progress bar and the summary
    payload: object  # the worker's argument (picklable)


@dataclass
class Result:
    key: str
    label: str
    status: str          # DONE, SKIPPED or FAILED
    reason: str = ""     # why it was skipped or failed
    value: object = None  # what the worker returned
    seconds: float = 0.0


def file_sha256(path, chunk=1 << 20):
    """SHA-256 (hex) of a file's bytes: the content hash that makes runs incremental."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(chunk), b""):
                h.update(block)
    except OSError as error:
        raise BRDFSlicesError(f"cannot read the file ({error.strerror or error})", path) from None
    return h.hexdigest()


def settings_sha256(settings):
    """SHA-256 (hex) of JSON-able settings (sorted keys), so changed options re-run a task."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()


def call(worker, payload):
    """Run ``worker(payload)`` and return ``(ok, value or reason, seconds)``; never raises
    for an error of the task (this is what runs inside a worker process)."""
    start = time.perf_counter()
    try:
        return True, worker(payload), time.perf_counter() - start
    except BRDFSlicesError as error:
        return False, str(error), time.perf_counter() - start
    except Exception as error:  # one bad input fails only itself
        return False, f"{type(error).__name__}: {error}", time.perf_counter() - start


def _result(task, ok, value, seconds):
    if ok:
        return Result(task.key, task.label, DONE, value=value, seconds=seconds)
    return Result(task.key, task.label, FAILED, reason=str(value), seconds=seconds)


DIED = "the worker process died (crashed or was killed) while exporting it"


def record_skipped(skipped, progress):
    """{key: result} of the skipped inputs, each counted by ``progress``: where a run starts."""
    done = {}
    for r in skipped:
        done[r.key] = r
        if progress:
            progress.update(r)
    return done


def run_tasks(tasks, worker, jobs=1, skipped=(), progress=None, initializer=None, in_process=False):
    """Run ``worker`` on every task; returns the results of ``skipped`` and ``tasks`` in order.

    ``jobs``: worker processes (at most one per task).  ``in_process``: run in this process,
    one after the other (Blender's own Python cannot start bpy worker processes).
    ``progress``: a :class:`Progress` (or None for none); ``initializer`` runs once in each
    worker process.
    """
    tasks = list(tasks)
    done = record_skipped(skipped, progress)

    def finish(task, result):
        done[task.key] = result
        if progress:
            progress.update(result)

    if in_process or not tasks:
        if initializer is not None and tasks:
            initializer()
        for task in tasks:
            finish(task, _result(task, *call(worker, task.payload)))
    else:
        context = multiprocessing.get_context("spawn")
        broken = []
        with cf.ProcessPoolExecutor(max_workers=max(1, min(int(jobs), len(tasks))), mp_context=context,
                                    initializer=initializer) as pool:
            futures = {pool.submit(call, worker, t.payload): t for t in tasks}
            for future in cf.as_completed(futures):
                task = futures[future]
                try:
                    finish(task, _result(task, *future.result()))
                except cf.process.BrokenProcessPool:
                    broken.append(task)
        # A dead process breaks the whole pool: run its unfinished tasks again, each alone.
        for task in sorted(broken, key=tasks.index):
            with cf.ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=initializer) as pool:
                try:
                    finish(task, _result(task, *pool.submit(call, worker, task.payload).result()))
                except cf.process.BrokenProcessPool:
                    finish(task, Result(task.key, task.label, FAILED, reason=DIED))
    if progress:
        progress.close()
    order = [r.key for r in skipped] + [t.key for t in tasks]
    return [done[k] for k in order]


class Progress:
    """A one-line progress bar on ``stream`` (stderr): redrawn in place on a terminal, one line
    per finished task otherwise (logs, CI)."""

    def __init__(self, total, title="batch", stream=None, width=24):
        self.total, self.title, self.width = int(total), title, width
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.counts = {DONE: 0, SKIPPED: 0, FAILED: 0}
        self.start = time.perf_counter()
        self._open = False
        if self.tty:
            self._draw(None)

    def update(self, result):
        self.counts[result.status] += 1
        self._draw(result)

    def _draw(self, result):
        n = sum(self.counts.values())
        filled = int(self.width * n / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        text = (f"{self.title} [{bar}] {n}/{self.total}  done {self.counts[DONE]}  skipped {self.counts[SKIPPED]}"
                f"  failed {self.counts[FAILED]}  {elapsed:.0f} s")
        if self.tty:
            self.stream.write("\r" + text + f"  {result.label[:30] if result else ''}".ljust(34))
            self._open = True
        else:
            self.stream.write(f"{text}  {result.status} {result.label}\n")
        self.stream.flush()

    def close(self):
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def counts(results):
    c = {DONE: 0, SKIPPED: 0, FAILED: 0}
    for r in results:
        c[r.status] += 1
    return c


def summary(results, title="batch", seconds=None):
    """The final report: counts, then one line per failed (with its reason) and skipped task."""
    c = counts(results)
    head = f"{title}: {len(results)} inputs: {c[DONE]} done, {c[SKIPPED]} skipped, {c[FAILED]} failed"
    if seconds is not None:
        head += f" in {seconds:.1f} s"
    lines = [head]
    lines += [f"  failed  {r.label}: {r.reason}" for r in results if r.status == FAILED]
    lines += [f"  skipped {r.label}: {r.reason}" for r in results if r.status == SKIPPED]
    return "\n".join(lines)
