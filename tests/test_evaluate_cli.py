"""Evaluation, the measured mask and the core CLI subcommands (run as the user runs them)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from brdf_slices.core import io, models
from brdf_slices.core.brdf import UTIA_GRID
from brdf_slices.core.evaluate import evaluate, format_table, measured_mask
from brdf_slices.core.reconstruct import METHODS, reconstruct
from brdf_slices.core.slices import measurement_plan, sample_count, simulate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "brdf_slices.cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


@pytest.fixture(scope="module")
def fabric():
    return models.tabulate(models.demo_fabric(), name="fabric")


def test_utia_plan_sample_count():
    plan = measurement_plan(UTIA_GRID)
    # 15 pairs with both elevations > 0 and θi ≤ θv: 2 × 48; five (0, θ) pairs: 48; (0, 0): 1
    assert sample_count(plan) == 15 * 96 + 5 * 48 + 1 == 1681
    assert sample_count(measurement_plan(UTIA_GRID, reciprocity=False)) == 25 * 96 + 10 * 48 + 1


def test_measured_mask_marks_samples_and_mirrors(fabric):
    m = simulate(fabric)
    mask = measured_mask(m)
    rec = reconstruct(m, "linear").values
    assert np.array_equal(rec[mask], fabric.values[mask])          # measured values are exact
    assert np.array_equal(mask, mask.transpose(2, 3, 0, 1))        # reciprocity
    assert mask[0].all() and mask[:, :, 0].all()                    # θ = 0 subspaces are measured
    assert mask[1, :, 3].sum() == 2 * 48 - 2                        # two slices crossing twice


def test_evaluate_report_shape(fabric):
    report = evaluate([fabric], ["linear", "hybrid"])
    assert set(report) >= {"materials", "summary", "default_method"}
    (mat,) = report["materials"]
    assert mat["name"] == "fabric"
    for method in ("linear", "hybrid"):
        assert set(mat["psnr"][method]) == {"raw", "log", "unmeasured"}
        assert mat["psnr"][method]["unmeasured"] < mat["psnr"][method]["raw"]
        assert set(report["summary"][method]) == {"raw_mean", "log_mean"}
    assert "fabric" in format_table(report)


def test_cli_simulate_reconstruct_evaluate(tmp_path, fabric):
    ref = tmp_path / "ref.bin"
    io.write_brdf(ref, fabric)
    meas = tmp_path / "meas.whatever"
    r = cli("simulate", str(ref), "-o", str(meas), "--alpha", "180", "--beta", "180")
    assert r.returncode == 0, r.stderr
    m = io.read_measurement(meas)                                   # the EXR format, whatever the name
    assert m.n_samples == 1681
    out = tmp_path / "rec.exr"
    r = cli("reconstruct", str(meas), "-o", str(out), "--method", "hybrid")
    assert r.returncode == 0, r.stderr
    rec = io.read_brdf(out)
    expected = reconstruct(m, "hybrid").values.astype(np.float32)   # the file holds float32 samples
    assert np.array_equal(rec.values.astype(np.float32), expected)
    js, png = tmp_path / "e.json", tmp_path / "e.png"
    r = cli("evaluate", str(ref), "demo:paint_isotropic", "--methods", "linear,auto", "--json", str(js),
            "--plot", str(png))
    assert r.returncode == 0, r.stderr
    report = json.loads(js.read_text())
    assert [m["name"] for m in report["materials"]] == ["ref", "paint_isotropic"]
    iso = report["materials"][1]["psnr"]
    assert iso["auto"]["raw"] >= iso["linear"]["raw"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, message", [
    (("reconstruct", "missing.exr", "-o", "x.bin"), "file not found"),
    (("reconstruct", "{meas}", "-o", "{tmp}/x.bin", "--method", "cubic"), "unknown method 'cubic'"),
    (("reconstruct", "{meas}", "-o", "{tmp}/x.txt"), "UTIA .bin or a mosaic .exr"),
    (("reconstruct", "{meas}", "-o", "{tmp}/no/such/dir/x.bin"), "does not exist"),
    (("simulate", "{meas}", "-o", "{tmp}/m.exr"), "not a full tabulated BRDF"),
    (("evaluate", "demo:nope"), "no built-in material 'nope'"),
    (("simulate", "{ref}", "-o", "{tmp}/m.exr", "--pairs", "15-30"), "--pairs takes"),
])
def test_cli_errors_are_clear_and_leave_nothing(tmp_path, fabric, args, message):
    ref, meas = tmp_path / "ref.bin", tmp_path / "meas.exr"
    io.write_brdf(ref, fabric)
    io.write_measurement(meas, simulate(fabric))
    before = set(os.listdir(tmp_path))
    r = cli(*[a.format(meas=meas, ref=ref, tmp=tmp_path) for a in args], cwd=tmp_path)
    assert r.returncode == 1
    assert message in r.stderr and r.stderr.startswith("brdfslices: error:")
    assert "Traceback" not in r.stderr
    assert set(os.listdir(tmp_path)) == before


def test_cli_bench_json(tmp_path):
    js = tmp_path / "b.json"
    r = cli("bench", "--repeat", "3", "--no-fine", "--json", str(js))
    assert r.returncode == 0, r.stderr
    figures = json.loads(js.read_text())
    assert set(figures["utia"]["prepare_ms"]) == set(figures["utia"]["apply_ms"]) == set(METHODS)


def test_distinct_directions_of_the_utia_plan():
    from brdf_slices.core.slices import PlannedSlice, distinct_directions
    plan = measurement_plan(UTIA_GRID)
    full = [PlannedSlice(k, a, b, tuple(np.arange(48) * 7.5)) for a in UTIA_GRID.theta for b in UTIA_GRID.theta
            for k in ("axial", "diagonal")]
    assert sample_count(full) == 3456                       # the paper's 36 · 96
    assert distinct_directions(full) == distinct_directions(plan) == 1421


def test_cli_reports_physical_problems_as_warnings(tmp_path, fabric):
    m = simulate(fabric)
    m.slices[5].values[3] = -0.5
    meas = tmp_path / "neg.exr"
    io.write_measurement(meas, m)
    r = cli("reconstruct", str(meas), "-o", str(tmp_path / "out.bin"))
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if line.startswith("brdfslices: warning:")]
    assert warnings == [f"brdfslices: warning: {meas}: 3 negative of 5043 measured values (kept as stored)"]
