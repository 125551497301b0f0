"""Where the time of one `halfvector` reconstruction of the bench's fine grid (θ 5°, φ 1°) goes, by phase.

Runs what ``bench`` times (``reconstruct`` of the demo fabric's fine slices, streamed rows) once with
the phases wrapped: wall and thread CPU of each, per thread, and the timeline of the streaming threads
(how long each was busy, how long it waited for the other at the end).  Phases nest: the search
(``nearest``) and its parts and the rows' ``apply`` run inside ``_block_values``; the stream's own phases
(``_block_values``, the alternatives, the front rule's ``part``/``put``, ``place_block``) add up to a
thread's busy time.

Figures (CPU seconds of the process and of each phase, both threads):

| phase | at 6bd4c41 (load 3.2) | at 2ae9e68 (load 1.7) | at edfa9d1 (load 3.5) |
|---|---|---|---|
| whole run (wall) | 26.0 s | 9.0 s | 9.6 s |
| whole run (CPU, of it system) | 28.9 s (7.6 s) | 14.7 s (1.3 s) | 9.3 s (0.7 s) |
| prepare (serial: left-out rows, front rule) | 0.7 s | 0.7 s | 0.8 s |
| search (``nearest``) | 12.5 s | 9.0 s | 4.5 s |
| the rows' sample numbers and weights spread over the orbits | ≈ 1.7 s | — (values spread instead) | — |
| rows applied | 1.7 s | 0.9 s | 0.4 s |
| front rule part / put | 3.7 / 1.6 s | 2.0 / 0.8 s | 1.9 / 0.7 s |
| ``place_block`` (first touch of the output, system time) | 6.7 s (6.4 s) | 0.4 s (0.2 s) | 0.5 s (0.2 s) |

At edfa9d1 the points the front rule replaces (share 1) are not searched where their whole orbit is
(42.6 % of the searched points), and the search's steps are cheaper (docs/fine-grid-cpu.txt; the same
run of 2ae9e68's tree at load 5.6: 19.3 s CPU, search 11.8 s).

``nice ./brdfslices bench`` on the fine grid (outputs in /work/scratch/s6h5-bench/): at 8214b65 8.7 s wall
(14.4 s CPU) at load 1.5 and 18.8 s (18.8 s CPU) at load 1.9–2.4 (the other jobs' share of the two
cores); at 54b25eb 9.6 and 9.1 s (15.3, 14.7 s CPU) at load 0.8 and 1.1; at badce2c 9.2, 9.3 and 11.1 s
(14.1–14.2 s CPU) at load 1.1–1.8; peak memory 1.73 × the output throughout.  At 6bd4c41 the committed
run was 18.7 s (32.8 s CPU) at load 1.1.

The first touch of the output depends on the machine: in transparent huge pages (numpy's default for
large arrays) it cost 1–7 s of system CPU here, varying from run to run with the state of the machine's
free memory; in base pages (``halfvector.small_pages``) 0.2–1.5 s.  The two streaming threads are
busy to the end (each idle < 0.1 s).

Run: ``nice .venv/bin/python benchmarks/fine_grid_phases.py`` (about 20 s, 1.5 GB).  With another tree's
package first on PYTHONPATH it times that tree (the phases it has).
"""

import argparse
import os
import resource
import threading
import time
from collections import defaultdict

from brdf_slices.commands import bench
from brdf_slices.core import models
from brdf_slices.core.reconstruct import DEFAULT_METHOD, clear_cache, front, halfvector, neighbours, operator, reconstruct

# (owner, attribute, label, level): level 0 a serial phase of the main thread, 1 a phase of a streaming
# thread (they add up to its busy time; ``_block`` only where ``_block_values`` is not there, older
# trees), 2 a part of a level-1 phase
PHASES = (
    (neighbours.SampleSlices, "__init__", "prepare: sample slices", 0),
    (halfvector.HalfVectorOperator, "_evidence_setup", "prepare: evidence (left-out rows)", 0),
    (front.FrontRule, "__init__", "prepare: front rule", 0),
    (halfvector.HalfVectorOperator, "_choose", "apply: choices", 0),
    (front.FrontRule, "accepted", "apply: front evidence", 0),
    (halfvector.HalfVectorOperator, "_block_values", "stream: a subspace's values", 1),
    (halfvector.HalfVectorOperator, "_block", "stream: rows of a subspace (_block)", 1),
    (halfvector.HalfVectorOperator, "_alternative", "stream: alternative rule", 1),
    (front.FrontRule, "part", "stream: front rule part", 1),
    (front.FrontRule, "put", "stream: front rule put", 1),
    (halfvector, "place_block", "stream: place_block", 1),
    (operator.SparseRows, "apply", "  rows applied", 2),
    (neighbours, "nearest", "  search (nearest)", 2),
    (neighbours, "_GeneralScores", "    general slices' features", 2),
    (neighbours._GeneralScores, "minima", "    general minima", 2),
    (neighbours._GeneralScores, "scores", "    chosen slices' scores", 2),
    (neighbours, "_rigid_scores_turned", "    rigid slices", 2),
    (neighbours, "_general_samples", "    chosen samples", 2),
    (neighbours, "exact_d2", "    exact D²", 2),
)


def _sys():
    """System CPU seconds of the calling thread so far (page faults, mapping and unmapping memory)."""
    return resource.getrusage(resource.RUSAGE_THREAD).ru_stime


def wrap(owner, name, label, events):
    f = getattr(owner, name, None)
    if f is None:   # (an older tree, with another tree's package first on PYTHONPATH)
        return
    if isinstance(f, type):   # a class: time its construction
        init = f.__init__

        def constructed(self, *args, **kwargs):
            t, c, k = time.perf_counter(), time.thread_time(), _sys()
            try:
                init(self, *args, **kwargs)
            finally:
                events.append((label, threading.get_ident(), t, time.perf_counter(), time.thread_time() - c,
                               _sys() - k))
        f.__init__ = constructed
        return
    static = isinstance(owner, type) and isinstance(owner.__dict__.get(name), staticmethod)

    def wrapper(*args, **kwargs):
        t, c, k = time.perf_counter(), time.thread_time(), _sys()
        try:
            return f(*args, **kwargs)
        finally:
            events.append((label, threading.get_ident(), t, time.perf_counter(), time.thread_time() - c,
                           _sys() - k))
    setattr(owner, name, staticmethod(wrapper) if static else wrapper)


def main():
    argparse.ArgumentParser(description=__doc__.split("\n")[0]).parse_args()
    m = bench.fine_measurement(models.demo_fabric())
    events = []
    for owner, name, label, _ in PHASES:
        wrap(owner, name, label, events)
    level = {label: lv for _, _, label, lv in PHASES}
    clear_cache()
    main_id = threading.get_ident()
    t0, c0, k0 = time.perf_counter(), time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_stime
    reconstruct(m, DEFAULT_METHOD)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"fine grid, {DEFAULT_METHOD}: {wall:.2f} s wall, {cpu:.1f} s CPU of the process "
          f"({resource.getrusage(resource.RUSAGE_SELF).ru_stime - k0:.1f} s of it system), load "
          f"{os.getloadavg()[0]:.1f}")
    workers = sorted({tid for _, tid, *_ in events if tid != main_id})
    stream = [e for e in events if level[e[0]] == 1]
    if any(e[0] == "stream: a subspace's values" for e in stream):   # (_block runs inside it)
        stream = [e for e in stream if e[0] != "stream: rows of a subspace (_block)"]
    begin, end = min(e[2] for e in stream), max(e[3] for e in stream)
    print(f"serial before the stream {begin - t0:.2f} s, the stream {end - begin:.2f} s, after it "
          f"{t0 + wall - end:.2f} s (wall)")
    for k, tid in enumerate(workers):
        mine = [e for e in stream if e[1] == tid]
        busy, busy_cpu = sum(e[3] - e[2] for e in mine), sum(e[4] for e in mine)
        print(f"  thread {k + 1}: busy {busy:.2f} s wall ({busy_cpu:.2f} s CPU), idle in the stream "
              f"{end - begin - busy:.2f} s, done {end - max(e[3] for e in mine):.2f} s before the end")
    totals = defaultdict(lambda: [0.0, 0.0, 0.0, 0, defaultdict(float)])
    for label, tid, a, b, c, k in events:
        t = totals[label]
        t[0] += b - a
        t[1] += c
        t[2] += k
        t[3] += 1
        t[4][tid] += c
    names = ["main"] + [f"thread {k + 1}" for k in range(len(workers))]
    print(f"{'phase':<40} {'calls':>6} {'wall s':>7} {'CPU s':>7} {'sys s':>6}   CPU by thread ({', '.join(names)})")
    for _, _, label, _ in PHASES:
        if label in totals:
            w, c, k, n, by = totals[label]
            per = " ".join(f"{by.get(tid, 0.0):6.2f}" for tid in [main_id] + workers)
            print(f"{label:<40} {n:6d} {w:7.2f} {c:7.2f} {k:6.2f}   {per}")


if __name__ == "__main__":
    main()
