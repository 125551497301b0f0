"""The measurement-plan advisor (core/plan.py, commands/plan.py)."""

import json

import numpy as np
import pytest

from brdf_slices.cli import main
from brdf_slices.core import metrics, models, plan
from brdf_slices.core.brdf import UTIA_GRID, Grid
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.core.reconstruct import reconstruct
from brdf_slices.core.slices import measurement_plan, sample_count, simulate

pytestmark = pytest.mark.slow  # numerics the other tests cover; not repeated in the compatibility runs


def test_candidates_respect_the_budget():
    plans = plan.candidate_plans(UTIA_GRID, focus_class=0.0)
    names = [p.name for p in plans]
    assert names == ["utia", "alpha-beta-90", "alpha-135-beta-45", "alpha-0", "retro-family", "focus-0", "utia-fine",
                     "elevations-0"]
    budget = sample_count(measurement_plan(UTIA_GRID))
    assert plans[0].slices == tuple(measurement_plan(UTIA_GRID)) and plans[0].n_samples == budget == 1681
    for p in plans:
        assert 0.97 * budget <= p.n_samples <= budget, p.name
    assert plans[4].families == ["axial", "diagonal", "retro"]
    focus = plans[5]
    sizes = {(s.theta_i, s.theta_v): len(s.phi_v) for s in focus.slices}
    assert sizes[(30.0, 30.0)] == 72 and sizes[(15.0, 30.0)] < 48 and sizes[(0.0, 30.0)] == 48
    fine, dense = plans[6:]
    assert fine.grid.theta.tolist() == [7.5 * k for k in range(11)] and dense.grid == fine.grid
    assert fine.slices == tuple(measurement_plan(fine.grid, pairs=[(a, b) for a in UTIA_GRID.theta
                                                                   for b in UTIA_GRID.theta if a <= b]))
    extra = {(s.theta_i, s.theta_v) for s in dense.slices} - {(s.theta_i, s.theta_v) for s in fine.slices}
    assert extra == {(7.5 + 15 * k, 7.5 + 15 * k) for k in range(5)}
    small = plan.candidate_plans(UTIA_GRID, budget=400)
    assert all(p.n_samples <= 400 for p in small)
    with pytest.raises(BRDFSlicesError, match="budget of 10"):
        plan.candidate_plans(UTIA_GRID, budget=10)


def test_measure_model_matches_simulate_on_the_grid():
    """On grid azimuths the exact evaluation equals the simulation from the table."""
    model = models.demo_fabric()
    cand = plan.candidate_plans(UTIA_GRID)[1]  # α = β = 90°
    exact = plan.measure_model(model, cand, UTIA_GRID)
    table = simulate(models.tabulate(model), cand.alpha, cand.beta, plan=list(cand.slices))
    np.testing.assert_allclose(exact.samples(), table.samples(), rtol=1e-12)


def test_more_of_the_table_never_scores_worse():
    """A plan measuring every azimuth scores at least as well as one measuring every other
    (with ``linear``: ``halfvector`` is 4 dB *better* with 24 samples per slice on this Ward,
    a defect of the method the advisor reports as it is, docs/plan.md)."""
    model = models.Ward(rho_d=0.3, rho_s=0.2, alpha_x=0.2, alpha_y=0.35, rotation=10)
    full = plan.candidate_plans(UTIA_GRID)[0]
    half = plan.Candidate("half", "every other azimuth", 180.0, 180.0, tuple(measurement_plan(UTIA_GRID, n_samples=24)))
    report = plan.evaluate_plans([full, half], {"simple": {"ward": model}}, method="linear", size=16)
    a, b = (r["materials"]["ward"] for r in report)
    assert a["table"] >= b["table"] and a["front"] >= b["front"] and a["left"] >= b["left"]
    ref = models.tabulate(model)
    truth = metrics.psnr(ref.values, reconstruct(simulate(ref), "linear").values)
    assert a["table"] == pytest.approx(truth, abs=0.01)  # the advisor's figure is the real one


def test_retro_slices_help_the_front_view():
    """With the light at the camera a retro-reflective material needs the φi = φv slice."""
    model = models.generality_families()["retro"]["retro_sign_red_0"]
    plans = [p for p in plan.candidate_plans(UTIA_GRID) if p.name in ("utia", "retro-family")]
    base, retro = plan.evaluate_plans(plans, {"retro": {"sign": model}}, size=16)
    assert retro["renders_db"]["front"] > base["renders_db"]["front"] + 5


def test_cli_json_shape(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "--budget", "300", "--materials", "paint_isotropic", "--sets", "demo", "--size", "12",
                 "--env", "none", "--grid", "15:15:60", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "utia" in text and "retro-family" in text and "elevations-0" in text and "best whole-table mean" in text
    report = json.loads(out.read_text())
    assert set(report) == {"budget", "method", "grid", "sets", "materials", "focus_class", "render_size",
                           "environment", "plans", "best"}
    assert report["budget"] == 300 and report["materials"] == ["paint_isotropic"] and report["environment"] is None
    assert report["grid"] == {"theta": [0.0, 15.0, 30.0, 45.0, 60.0], "phi_step": 15.0}
    assert len(report["plans"]) == 8 and report["best"] in [p["name"] for p in report["plans"][:6]]
    for p in report["plans"]:
        assert p["n_samples"] <= 300 and set(p["renders_db"]) == {"front", "left"}
        assert set(p["table_psnr_db"]) == {"mean", "min"} and p["per_class_db"]
        assert set(p["materials"]["paint_isotropic"]) >= {"set", "table", "per_class", "front", "left"}
        assert p["per_set"]["demo"]["table"] == p["table_psnr_db"]["mean"]
        assert p["theta_step"] == (7.5 if p["name"] in ("utia-fine", "elevations-0") else 15.0)


@pytest.mark.parametrize("argv, message", [
    (["plan", "--budget", "0"], "positive"),
    (["plan", "--sets", "nosuch"], "unknown model set"),
    (["plan", "--materials", "nosuch", "--sets", "demo"], "no material nosuch"),
    (["plan", "--size", "2"], "at least 8"),
    (["plan", "--json", "/nonexistent/folder/x.json"], "does not exist"),
    (["plan", "--grid", "15:7.5"], "THETA_STEP:PHI_STEP:THETA_MAX"),
    (["plan", "--grid", "15:7.5:95"], "0 < THETA_MAX < 90"),
    (["plan", "--plans", "nosuch", "--materials", "paint_isotropic", "--grid", "15:15:60"], "no candidate plan nosuch"),
])
def test_cli_errors(argv, message, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "brdfslices: error:" in err and message in err and "Traceback" not in err


def test_cli_keeps_the_named_plans_and_draws_a_sheet(tmp_path):
    out, sheet = tmp_path / "plan.json", tmp_path / "sheet.png"
    assert main(["plan", "--materials", "paint_isotropic,fibre_blond_35", "--size", "8", "--env", "none",
                 "--grid", "15:15:60", "--plans", "alpha-0,utia", "--json", str(out), "--sheet", str(sheet)]) == 0
    assert [p["name"] for p in json.loads(out.read_text())["plans"]] == ["utia", "alpha-0"]
    data = sheet.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (3 * 64, 2 * 2 * 64)  # reference + 2 plans; 2 materials × front, left


def test_other_grid():
    grid = Grid.regular(15.0, 15.0, 60.0)
    plans = plan.candidate_plans(grid, focus_class=15.0)
    assert plans[0].n_samples == sample_count(measurement_plan(grid)) and plans[-1].name == "elevations-15"
    extra = {(s.theta_i, s.theta_v) for s in plans[-1].slices} - {(s.theta_i, s.theta_v) for s in plans[-2].slices}
    assert extra == {(7.5, 22.5), (22.5, 37.5), (37.5, 52.5)}
