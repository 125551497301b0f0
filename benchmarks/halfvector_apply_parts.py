"""Where the default method's time goes on the UTIA plan (α = β = 180°, the bench's demo fabric):
prepare with and without issue 12's front rule, and the kept apply step by step, the fastest of
``--repeat`` runs each (milliseconds, wall and CPU; the cores are shared, so the fastest run is
the one the other jobs disturbed least; the steps in wall time).

Run: ``nice .venv/bin/python benchmarks/halfvector_apply_parts.py [--repeat 300] [--param NAME=VALUE]``
(about 20 s); ``--channels N`` times N channels (what is fixed, what grows per channel);
``--sweep NAME=V1,V2,...`` instead times the apply for each value of one parameter, the values
taken in turn each round (so the load disturbs them alike).
The steps are those of ``HalfVectorOperator.apply`` with kept rows, in order: the left-out
errors of the rows and the direction metric's test (``_direction_choice``), choosing the rules, the
front rule's readings (one gather of the turned rigid samples, the lobe rows, the D rows, the
factor), its evidence, the rows' representatives still read, the taper blends and the table gather.
"""

import argparse
import os
import time

import numpy as np

from brdf_slices.core import models
from brdf_slices.core.reconstruct import clear_cache, prepare
from brdf_slices.core.reconstruct.halfvector import blend_taper
from brdf_slices.core.reconstruct.operator import channel_major
from brdf_slices.core.slices import simulate


def fastest(fn, repeat, setup=None):
    """Wall and CPU milliseconds of the fastest of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        if setup is not None:
            setup()
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append((time.perf_counter() - t0, time.process_time() - c0))
    return tuple(1e3 * np.min(times, axis=0))


def apply_steps(op, samples):
    """Milliseconds of each step of one kept apply (the operator's own code, step by step)."""
    marks = [time.perf_counter()]
    samples_t = channel_major(samples, op.n_samples)
    _, _, errors = op._direction_choice(samples_t, None)
    marks.append(time.perf_counter())
    chosen, errors = op._choose(samples_t.T, errors)
    rules, samples_c, n_c = dict(chosen), np.ascontiguousarray(samples_t.T), samples_t.shape[0]
    marks.append(time.perf_counter())
    orbit, n_v = op.orbit_rows(chosen), op._front.n_values
    values = np.empty((n_v + orbit.n_slots * orbit.perms.shape[0] + op._front.n_taper, n_c))
    op._front.values_into(samples_c, values[:n_v])
    marks.append(time.perf_counter())
    keys, exclude = op._front_choice(rules, op._front.accepted(samples_c, values[:n_v], errors))
    groups, n_rows, source, taper = op._apply_plan(chosen, orbit, keys, exclude, n_c)
    marks.append(time.perf_counter())
    orbit.values(samples_c, values[n_v:n_v + n_rows], groups)
    marks.append(time.perf_counter())
    blend_taper(values, n_v + n_rows, taper, np.array([keys.get(sub, 1.0) for sub in op._front.kept_keys]))
    marks.append(time.perf_counter())
    np.take(values, source, axis=0)
    marks.append(time.perf_counter())
    return 1e3 * np.diff(marks), n_rows // orbit.perms.shape[0], orbit.n_reps


def sweep(spec, repeat, chosen):
    """Fastest apply (wall, CPU) for each value of one parameter, the values taken in turn each round
    (a burst of five applies each, so each is timed with its own data in the caches, as in ``bench``)."""
    name, values = spec.split("=", 1)
    m = simulate(models.tabulate(models.demo_fabric()))
    samples = m.samples()
    ops = [prepare(m, "halfvector", **dict(chosen, **{name: float(v)})) for v in values.split(",")]
    times = np.full((len(ops), 2), np.inf)
    for op in ops:
        op.apply(samples)
    for _ in range(max(1, repeat // 5)):
        for k, op in enumerate(ops):
            times[k] = np.minimum(times[k], fastest(lambda: op.apply(samples), 5))
    print(f"UTIA plan, demo fabric, load {os.getloadavg()[0]:.1f}; apply, fastest of {repeat} in interleaved bursts of 5, "
          "ms wall (CPU)")
    for v, (wall, cpu) in zip(values.split(","), times):
        print(f"  {name}={v:8s} {wall:6.3f} ({cpu:6.3f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=300)
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="a halfvector parameter for the first row and the steps (repeatable)")
    parser.add_argument("--channels", type=int, default=3,
                        help="channels of the samples (the demo's 3, cut or repeated scaled): what grows per channel")
    parser.add_argument("--sweep", metavar="NAME=V1,V2,...",
                        help="instead: the apply of each value of one parameter, interleaved rounds (equal load)")
    args = parser.parse_args()
    chosen = {name: float(value) for name, value in (p.split("=", 1) for p in args.param)}
    if args.sweep:
        return sweep(args.sweep, args.repeat, chosen)
    m = simulate(models.tabulate(models.demo_fabric()))
    samples = m.samples()
    samples = np.ascontiguousarray(np.concatenate([samples * 0.5 ** k for k in range(-(-args.channels // 3))],
                                                  axis=1)[:, :args.channels])
    print(f"UTIA plan, demo fabric ({args.channels} channels), load {os.getloadavg()[0]:.1f}; fastest of "
          f"{args.repeat} (prepare: of 10), ms wall (CPU)")
    for label, params in ((" ".join(["halfvector"] + args.param), chosen),
                          ("halfvector, front_ratio=0", {"front_ratio": 0.0})):
        made = fastest(lambda: prepare(m, "halfvector", **params), 10, clear_cache)
        op = prepare(m, "halfvector", **params)
        op.apply(samples)
        used = fastest(lambda: op.apply(samples), args.repeat)
        print(f"{label:28s} prepare {made[0]:6.1f} ({made[1]:6.1f})   apply {used[0]:6.3f} ({used[1]:6.3f})")
    op = prepare(m, "halfvector", **chosen)
    op.apply(samples)
    runs = [apply_steps(op, samples) for _ in range(args.repeat)]
    steps = np.min([r[0] for r in runs], axis=0)
    names = ("left-out errors, direction", "rules chosen", "front rule readings", "its evidence",
             "rows' representatives", "taper blends", "table gather")
    for name, ms in zip(names, steps):
        print(f"  {name:24s} {ms:6.3f}")
    print(f"  {'sum of the fastest':24s} {steps.sum():6.3f}   (value slots read: {runs[0][1]}, for {runs[0][2]} representatives)")


if __name__ == "__main__":
    main()
