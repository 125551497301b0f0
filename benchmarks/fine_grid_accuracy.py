"""Raw PSNR on the bench's fine grid (θ 5°, φ 1°): the default against ``linear``.

Run: ``OMP_NUM_THREADS=1 nice .venv/bin/python benchmarks/fine_grid_accuracy.py`` (about 30 s of CPU and
2.5 GB of memory: the 796 MB reference and one reconstruction at a time).  The measurement is the
bench's (``commands/bench.py``: the demo fabric's slices evaluated directly on the fine plan); the
reference is the model tabulated on the same grid.  ``--material NAME`` takes a demo material instead
of the demo fabric; ``--points N ...`` reconstructs with long slices scored at each N points
(``neighbours.LONG``, default 24) and skips ``linear``.
"""

import argparse
import time

from brdf_slices.commands import bench
from brdf_slices.core import metrics, models
from brdf_slices.core.reconstruct import DEFAULT_METHOD, clear_cache, neighbours, reconstruct


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--material", help="a demo material (default: the demo fabric)")
    parser.add_argument("--points", type=int, nargs="+", help="points a long slice is scored at")
    args = parser.parse_args()
    model = models.demo_materials()[args.material] if args.material else models.demo_fabric()
    m = bench.fine_measurement(model)
    ref = models.tabulate(model, grid=bench.FINE_GRID).values
    runs = [(DEFAULT_METHOD, None), ("linear", None)] if not args.points else [(DEFAULT_METHOD, n) for n in args.points]
    for method, points in runs:
        if points is not None:
            neighbours.LONG = points
            clear_cache()
        t0, c0 = time.perf_counter(), time.process_time()
        rec = reconstruct(m, method)
        print(f"{args.material or 'demo fabric'}: {method}{' (streamed)' if rec.metadata.get('rows') == 'streamed' else ''}"
              f"{'' if points is None else f', long slices at {points} points'}: "
              f"{metrics.psnr(ref, rec.values):.2f} dB in {time.perf_counter() - t0:.1f} s "
              f"(CPU {time.process_time() - c0:.1f} s)", flush=True)
        del rec


if __name__ == "__main__":
    main()
