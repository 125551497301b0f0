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
* ``skipped``: decided by the caller before the run (unchanged input) and passed in;
* ``cancelled``: not run, because the run was stopped (Ctrl-C, SIGTERM: ``stop``) or ended by a
  :class:`FatalError` (the output cannot be written), which is then raised to the caller.

Each result is handed to ``on_result`` in the calling process as soon as it arrives (the library
records it at once).  A stopped run kills its workers, which also die with their parent
(issue 13: no worker of a crashed run goes on writing).  One bad input fails only itself.
Worker processes inherit the environment (``TMPDIR``, ``BLENDER_USER_RESOURCES``, ...).  :mod:`core.distributed` runs the same tasks on Dask.
"""

import concurrent.futures as cf
import hashlib
import json
import multiprocessing
import os
import sys
import threading
import time
from dataclasses import dataclass

from .cancel import Cancelled
from .errors import BRDFSlicesError

__all__ = ["DONE", "SKIPPED", "FAILED", "CANCELLED", "Task", "Result", "FatalError", "file_sha256",
           "settings_sha256", "call", "run_tasks", "Progress", "summary", "counts"]

DONE, SKIPPED, FAILED, CANCELLED = "done", "skipped", "failed", "cancelled"
FATAL = "fatal"  # a worker's answer only: the run ends (FatalError), no Result has this status
STATUSES = (DONE, SKIPPED, FAILED, CANCELLED)


@dataclass
class Task:
    key: str        # unique id of the input (e.g. its absolute path)
    label: str      # short name for the progress bar and the summary
    payload: object  # the worker's argument (picklable)


@dataclass
class Result:
    key: str
    label: str
    status: str          # DONE, SKIPPED, FAILED or CANCELLED
    reason: str = ""     # why it was skipped, failed or not run
    value: object = None  # what the worker returned
    seconds: float = 0.0


class FatalError(BRDFSlicesError):
    """An error that ends the whole run, not only its task: the output cannot be written (a full
    disk, a read-only or vanished folder), so every other task would fail the same way.  A worker
    raises it; :func:`run_tasks` then ends the other workers and raises it to the caller."""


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
    """Run ``worker(payload)`` and return ``(status, value or reason, seconds)`` with status DONE,
    FAILED, FATAL (:class:`FatalError`) or CANCELLED (:class:`core.cancel.Cancelled`); never
    raises for an error of the task (this is what runs inside a worker process)."""
    start = time.perf_counter()
    try:
        return DONE, worker(payload), time.perf_counter() - start
    except FatalError as error:
        return FATAL, str(error), time.perf_counter() - start
    except Cancelled as error:
        return CANCELLED, f"cancelled ({error})", time.perf_counter() - start
    except BRDFSlicesError as error:
        return FAILED, str(error), time.perf_counter() - start
    except Exception as error:  # one bad input fails only itself
        return FAILED, f"{type(error).__name__}: {error}", time.perf_counter() - start


def _result(task, status, value, seconds):
    if status == DONE:
        return Result(task.key, task.label, DONE, value=value, seconds=seconds)
    return Result(task.key, task.label, status, reason=str(value), seconds=seconds)


DIED = "the worker process died (crashed or was killed) while exporting it"
NOT_RUN = "not run: the run was interrupted"


def record_skipped(skipped, progress):
    """{key: result} of the skipped inputs, each counted by ``progress``: where a run starts."""
    done = {}
    for r in skipped:
        done[r.key] = r
        if progress:
            progress.update(r)
    return done


class Collector:
    """The results of a run as they arrive (in the calling process): ``on_result`` first (e.g.
    the library records a finished material at once), then the progress; a FATAL answer or a
    stop request ends the run.  Shared by :func:`run_tasks` and :func:`core.distributed.run_tasks_dask`."""

    def __init__(self, tasks, skipped, progress, on_result, stop):
        self.tasks, self.skipped, self.progress = list(tasks), list(skipped), progress
        self.on_result, self.stop = on_result, stop
        self.done = record_skipped(skipped, progress)
        self.fatal = None

    @property
    def ended(self):
        return self.fatal is not None or bool(self.stop is not None and self.stop.requested)

    def add(self, task, result):
        if result.status == FATAL:
            self.fatal = self.fatal or result.reason
            return
        if result.status == CANCELLED and self.stop is not None:
            self.stop.request(result.reason)
        self.done[task.key] = result
        if self.on_result is not None:
            self.on_result(result)
        if self.progress:
            self.progress.update(result)

    def results(self):
        """All results in order (inputs not run: CANCELLED); raises the FatalError if one came."""
        if self.progress:
            self.progress.close()
        if self.fatal is not None:
            raise FatalError(self.fatal)
        order = [r.key for r in self.skipped] + [t.key for t in self.tasks]
        by_key = {t.key: t for t in self.tasks}
        return [self.done.get(k) or Result(k, by_key[k].label, CANCELLED, reason=NOT_RUN) for k in order]


def _watch_parent(parent):
    """Worker side: end this process when the process that started it is gone, so no worker
    of a crashed run goes on writing (Linux: at once, by the kernel; elsewhere within 0.5 s)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(1)
    if os.name == "nt":
        return

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, daemon=True).start()


def _worker_init(parent, initializer):
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the caller decides
    _watch_parent(parent)
    if initializer is not None:
        initializer()


def _end_pool(pool, now):
    """Shut a pool down; ``now``: cancel what has not started and kill its worker processes
    (their unfinished output is in staging, which the next run removes)."""
    if not now:
        pool.shutdown(wait=True)
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        try:
            p.kill()
        except (OSError, ValueError):
            pass
    for p in processes:
        p.join(10)
    pool.shutdown(wait=True)


def _pool(context, workers, initializer):
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init,
                                  initargs=(os.getpid(), initializer))


def _drain(pool, futures, collect, broken):
    """Collect ``futures`` (future -> task) as they finish, until all are in or the run ends."""
    pending = dict(futures)
    while pending and not collect.ended:
        finished, _ = cf.wait(pending, timeout=0.2, return_when=cf.FIRST_COMPLETED)
        for future in finished:
            task = pending.pop(future)
            try:
                collect.add(task, _result(task, *future.result()))
            except cf.process.BrokenProcessPool:
                broken.append(task)
            if collect.ended:
                break


def run_tasks(tasks, worker, jobs=1, skipped=(), progress=None, initializer=None, in_process=False,
              on_result=None, stop=None):
    """Run ``worker`` on every task; returns the results of ``skipped`` and ``tasks`` in order.

    ``jobs``: worker processes (at most one per task).  ``in_process``: run in this process,
    one after the other (Blender's own Python cannot start bpy worker processes).
    ``progress``: a :class:`Progress` (or None for none); ``initializer`` runs once in each
    worker process.  ``on_result(result)`` runs here for each finished task as it finishes (if it
    raises, the workers are ended and the error goes to the caller).  ``stop``: an object whose
    ``requested`` becomes true to end the run (``core.cancel.Interrupts``: Ctrl-C, SIGTERM);
    the workers are then ended and the tasks not finished come back CANCELLED.  A worker's
    :class:`FatalError` ends the run the same way and is raised here.
    """
    collect = Collector(tasks, skipped, progress, on_result, stop)
    tasks = collect.tasks
    if in_process or not tasks:
        if initializer is not None and tasks:
            initializer()
        for task in tasks:
            if collect.ended:
                break
            collect.add(task, _result(task, *call(worker, task.payload)))
        return collect.results()
    context = multiprocessing.get_context("spawn")
    broken = []
    pool = _pool(context, max(1, min(int(jobs), len(tasks))), initializer)
    try:
        _drain(pool, {pool.submit(call, worker, t.payload): t for t in tasks}, collect, broken)
    except BaseException:
        _end_pool(pool, now=True)
        raise
    _end_pool(pool, now=collect.ended)
    # A dead process breaks the whole pool: run its unfinished tasks again, each alone.
    for task in sorted(broken, key=tasks.index):
        if collect.ended:
            break
        pool = _pool(context, 1, initializer)
        again = []
        try:
            _drain(pool, {pool.submit(call, worker, task.payload): task}, collect, again)
        except BaseException:
            _end_pool(pool, now=True)
            raise
        _end_pool(pool, now=collect.ended or bool(again))
        if again:
            collect.add(task, Result(task.key, task.label, FAILED, reason=DIED))
    return collect.results()


class Progress:
    """A one-line progress bar on ``stream`` (stderr): redrawn in place on a terminal, one line
    per finished task otherwise (logs, CI)."""

    def __init__(self, total, title="batch", stream=None, width=24):
        self.total, self.title, self.width = int(total), title, width
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.counts = dict.fromkeys(STATUSES, 0)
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
    c = dict.fromkeys(STATUSES, 0)
    for r in results:
        c[r.status] += 1
    return c


def summary(results, title="batch", seconds=None):
    """The final report: counts, then one line per failed (with its reason) and skipped task
    (the inputs an interrupted run did not reach are only counted)."""
    c = counts(results)
    head = f"{title}: {len(results)} inputs: {c[DONE]} done, {c[SKIPPED]} skipped, {c[FAILED]} failed"
    if c[CANCELLED]:
        head += f", {c[CANCELLED]} not run (interrupted)"
    if seconds is not None:
        head += f" in {seconds:.1f} s"
    lines = [head]
    lines += [f"  failed  {r.label}: {r.reason}" for r in results if r.status == FAILED]
    lines += [f"  skipped {r.label}: {r.reason}" for r in results if r.status == SKIPPED]
    return "\n".join(lines)
