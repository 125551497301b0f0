"""Start-up time of the command line: ``python -m brdf_slices.cli reconstruct --help`` (parser
built, every subcommand module imported, nothing run), the median of N runs in fresh processes.

    nice .venv/bin/python benchmarks/cli_startup.py [N]
"""

import statistics
import subprocess
import sys
import time


def main(n=5):
    times = []
    for _ in range(n):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "brdf_slices.cli", "reconstruct", "--help"], check=True,
                       stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    print(f"cli start-up (reconstruct --help): median {statistics.median(times):.2f} s, "
          f"min {min(times):.2f} s of {n} runs")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
