"""Determinism (issue 7): the same input gives bit-identical files across runs in separate processes.

Two fresh interpreters (different hash seeds, different working folders) tabulate the demo
material, simulate its measurement and write every format; the files must be byte-identical.
Both EXR backends are checked (the OpenEXR package and the numpy codec).
"""

import os
import subprocess
import sys
import textwrap

import pytest

WRITER = textwrap.dedent("""
    import json, sys
    from brdf_slices.core import io, lut, models
    from brdf_slices.core.formats import exr, measurement_io, utia
    from brdf_slices.core.brdf import Grid
    from brdf_slices.core.slices import simulate
    from brdf_slices.operators import storage

    folder, backend = sys.argv[1], sys.argv[2]
    exr.FORCE_BACKEND = backend
    brdf = models.tabulate(models.demo_fabric())                      # UTIA grid
    small = models.tabulate(models.demo_fabric(), Grid.regular(15.0, 15.0, 75.0))
    m = simulate(brdf, alpha=179.3, beta=180.0, n_samples=24, phi_offset=3.75)
    m.metadata = {"device": "test", "b": [1, 2], "a": "ü"}
    utia.write_utia_bin(f"{folder}/brdf.bin", brdf)
    utia.write_utia_mosaic(f"{folder}/brdf.exr", brdf)
    utia.write_utia_mosaic(f"{folder}/small-none.exr", small, orientation="matrix", compression="NONE")
    measurement_io.write_measurement(f"{folder}/measurement.exr", m)
    measurement_io.write_measurement_csv(f"{folder}/measurement.csv", m)
    lut.write_lut(f"{folder}/lut.exr", small)
    # round trips: what was read is written again identically
    io.write_measurement(f"{folder}/again.exr", io.read_measurement(f"{folder}/measurement.exr"))
    io.write_measurement(f"{folder}/again.csv", io.read_measurement(f"{folder}/measurement.csv"))
    io.write_brdf(f"{folder}/again.bin", io.read_brdf(f"{folder}/brdf.bin"))
    block = {}
    storage.store(block, m)
    group = block[storage.KEY]
    with open(f"{folder}/stored.json", "w") as f:
        json.dump({k: (v.tobytes().hex() if hasattr(v, "tobytes") else v) for k, v in sorted(group.items())}, f)
""")

FILES = ["brdf.bin", "brdf.exr", "small-none.exr", "measurement.exr", "measurement.csv", "lut.exr",
         "again.exr", "again.csv", "again.bin", "stored.json"]


def _run(folder, backend, hash_seed):
    folder.mkdir()
    env = dict(os.environ, PYTHONHASHSEED=str(hash_seed))
    done = subprocess.run([sys.executable, "-c", WRITER, str(folder), backend], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return {name: (folder / name).read_bytes() for name in FILES}


@pytest.mark.parametrize("backend", ["openexr", "numpy"])
def test_outputs_are_bit_identical_across_processes(tmp_path, backend):
    first = _run(tmp_path / "a", backend, 1)
    second = _run(tmp_path / "b", backend, 2)
    for name in FILES:
        assert first[name] == second[name], f"{name} differs between two runs ({backend} backend)"
    assert first["again.exr"] == first["measurement.exr"]
    assert first["again.csv"] == first["measurement.csv"]
    assert first["again.bin"] == first["brdf.bin"]
    assert len(first["brdf.bin"]) == 3 * 288 * 288 * 8
