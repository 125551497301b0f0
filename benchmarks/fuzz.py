"""Longer fuzzing campaigns over every reader (issue 7); the CI portion is tests/fuzz/test_fuzz.py.

    .venv/bin/python benchmarks/fuzz.py --per-reader 50000            # seeded mutation loop
    .venv/bin/python benchmarks/fuzz.py --per-reader 20000 --atheris  # coverage-guided (atheris)

Prints, per reader, the inputs tried, the inputs that failed and each distinct failure with the
command that reproduces it.  The mutation loop is tests/fuzz/fuzz_harness.py, run in one
memory-capped subprocess per reader (``--workers`` at a time); ``--atheris`` feeds the same
readers and the same pass/fail rule from atheris (``pip install atheris``, cp311 wheels exist
for Linux x86_64), seeded with the harness's seed files; stored .blend data is not bytes, so
that target always uses the mutation loop.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FUZZ = ROOT / "tests" / "fuzz"
sys.path.insert(0, str(FUZZ))


def _env():
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def run_loop(target, n, seed, memory_mb, folder):
    out = Path(folder) / f"{target}.json"
    command = [sys.executable, str(FUZZ / "fuzz_harness.py"), "--target", target, "-n", str(n), "--seed", str(seed),
               "--memory-mb", str(memory_mb), "--json", str(out), "--save", str(Path(folder) / "failures")]
    done = subprocess.run(command, env=_env(), capture_output=True, text=True)
    if done.returncode != 0 or not out.exists():
        return {"target": target, "inputs": 0, "failed_inputs": -1, "seconds": 0,
                "failures": [{"kind": "worker crash", "detail": done.stderr[-500:], "where": "", "count": 1,
                              "indices": []}]}
    return json.loads(out.read_text())


def run_atheris(target, n, memory_mb, folder):
    out = Path(folder) / f"{target}.json"
    # libFuzzer keeps its corpus and mutation buffers in the same address space (2 MB .bin inputs)
    command = [sys.executable, __file__, "--atheris-worker", target, "--per-reader", str(n),
               "--memory-mb", str(max(memory_mb, 2000)), "--json", str(out)]
    t0 = time.perf_counter()
    done = subprocess.run(command, env=_env(), capture_output=True, text=True, cwd=folder)
    if not out.exists():
        return {"target": target, "inputs": 0, "failed_inputs": -1, "seconds": round(time.perf_counter() - t0, 1),
                "failures": [{"kind": "worker crash", "detail": done.stderr[-500:], "where": "", "count": 1,
                              "indices": []}]}
    return json.loads(out.read_text())


def atheris_worker(target_name, n, memory_mb, json_path):
    """One target under atheris; failures are counted (not raised) so the campaign runs to the end."""
    import atheris
    with atheris.instrument_imports():
        import fuzz_harness as harness
    if memory_mb:
        harness.limit_memory(memory_mb)
    target = harness.TARGETS[target_name]
    folder = tempfile.mkdtemp(prefix="atheris-")
    corpus = Path(folder) / "corpus"
    corpus.mkdir()
    seeds = target.make_seeds(folder)
    for k, seed in enumerate(seeds):
        data = seed.data if isinstance(seed, harness.ExrSeed) else seed.encode() if isinstance(seed, str) else seed
        (corpus / f"seed{k}").write_bytes(data)
    workdir = tempfile.mkdtemp(prefix="atheris-work-", dir=harness._fast_folder())
    import signal
    signal.signal(signal.SIGALRM, harness._alarm)
    state = {"inputs": 0, "failed": 0, "failures": {}, "t0": time.perf_counter()}

    def write_summary():
        summary = {"target": target_name, "inputs": state["inputs"], "failed_inputs": state["failed"],
                   "failures": sorted(state["failures"].values(), key=lambda e: -e["count"]),
                   "seconds": round(time.perf_counter() - state["t0"], 1), "engine": "atheris"}
        Path(json_path).write_text(json.dumps(summary))

    def one_input(data):
        index = state["inputs"]
        state["inputs"] += 1
        failure, _ = harness.run_one(target, bytes(data), workdir, index, 2.0)
        if failure is not None:
            state["failed"] += 1
            key = f"{failure[0]} {failure[2] or failure[1][:60]}"
            entry = state["failures"].setdefault(key, {"kind": failure[0], "detail": failure[1], "where": failure[2],
                                                       "count": 0, "indices": []})
            entry["count"] += 1
            if len(entry["indices"]) < 3:
                saved = Path(folder) / f"failure-{target_name}-{index}{target.suffix}"
                saved.write_bytes(bytes(data))
                entry["indices"].append(str(saved))
        if state["inputs"] % 500 == 0 or state["inputs"] >= n:
            write_summary()

    import atexit
    atexit.register(write_summary)
    atheris.Setup([sys.argv[0], f"-runs={n}", "-max_len=2200000", "-rss_limit_mb=0", "-timeout=10", str(corpus)],
                  one_input)
    atheris.Fuzz()


def main(argv=None):
    parser = argparse.ArgumentParser(description="Fuzz every reader of BRDF Slices.")
    parser.add_argument("--per-reader", type=int, default=20000, help="inputs per reader")
    parser.add_argument("--seed", type=int, default=1, help="seed of the mutation loop (CI uses 0)")
    parser.add_argument("--targets", nargs="*", help="readers to fuzz (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--memory-mb", type=int, default=400, help="address space per worker above start-up")
    parser.add_argument("--atheris", action="store_true", help="coverage-guided with atheris where inputs are bytes")
    parser.add_argument("--atheris-worker", help=argparse.SUPPRESS)
    parser.add_argument("--json", help="write all summaries to this file")
    args = parser.parse_args(argv)
    if args.atheris_worker:
        atheris_worker(args.atheris_worker, args.per_reader, args.memory_mb, args.json)
        return 0
    import fuzz_harness as harness
    targets = args.targets or list(harness.TARGETS)
    folder = tempfile.mkdtemp(prefix="brdfslices-fuzz-")

    def one(target):
        if args.atheris and harness.TARGETS[target].suffix is not None:
            return run_atheris(target, args.per_reader, args.memory_mb, folder)
        return run_loop(target, args.per_reader, args.seed, args.memory_mb, folder)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(args.workers) as pool:
        results = list(pool.map(one, targets))
    print(f"{'reader':18} {'engine':9} {'inputs':>8} {'failed':>7} {'seconds':>8}")
    for r in results:
        print(f"{r['target']:18} {r.get('engine', 'mutation'):9} {r['inputs']:8d} {r['failed_inputs']:7d} "
              f"{r['seconds']:8.1f}")
    for r in results:
        for f in r["failures"]:
            first = f["indices"][0] if f["indices"] else None
            how = (f"python tests/fuzz/fuzz_harness.py --target {r['target']} --seed {args.seed} --index {first}"
                   if isinstance(first, int) else f"input saved as {first}")
            print(f"  {r['target']}: {f['count']} × {f['kind']} at {f['where']}: {f['detail'][:140]}\n      {how}")
    print(f"total {sum(r['inputs'] for r in results)} inputs in {time.perf_counter() - t0:.0f} s; failure inputs "
          f"saved under {folder}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
