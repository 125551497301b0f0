"""Raw PSNR on the bench's fine grid (θ 5°, φ 1°): the default against ``linear``.

Run: ``OMP_NUM_THREADS=1 nice .venv/bin/python benchmarks/fine_grid_accuracy.py`` (about 1.5 min of CPU
and 2.5 GB of memory: the 796 MB reference and one reconstruction at a time).  The measurement is the
bench's (``commands/bench.py``: the demo fabric's slices evaluated directly on the fine plan); the
reference is the model tabulated on the same grid.
"""

import time

from brdf_slices.commands import bench
from brdf_slices.core import metrics, models
from brdf_slices.core.reconstruct import DEFAULT_METHOD, reconstruct


def main():
    model = models.demo_fabric()
    m = bench.fine_measurement(model)
    ref = models.tabulate(model, grid=bench.FINE_GRID).values
    for method in (DEFAULT_METHOD, "linear"):
        t0 = time.perf_counter()
        rec = reconstruct(m, method)
        print(f"{method}{' (streamed)' if rec.metadata.get('rows') == 'streamed' else ''}: "
              f"{metrics.psnr(ref, rec.values):.2f} dB in {time.perf_counter() - t0:.1f} s", flush=True)
        del rec


if __name__ == "__main__":
    main()
