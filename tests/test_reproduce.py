"""The one-command reproduction runs end to end (quick mode) and writes every promised file."""

import json

import pytest

from experiments import reproduce
from experiments.config import CONTROLLERS
from experiments.report import controller_from_dict

EXPECTED = ["summary.json", "table2_eigenvalues.json", "table3_parameters.json",
            "table4_time_domain.json", "table4_time_domain.csv", "robustness.json",
            "controllers.json", "modal_tables.txt", "report.md", "fig7_membership.png",
            "fig8_speed_deviation.png", "fig9_rotor_angle.png", "fig_s_plane.png",
            "fig_ga_convergence.png", "fig_wind_power_curve.png", "fig_robustness.png"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert reproduce.main(["--quick", "--out", str(out)]) == 0
    return out


def test_quick_run_writes_every_file(quick_run):
    missing = [name for name in EXPECTED if not (quick_run / name).is_file()]
    assert missing == []


def test_summary_has_every_controller_regime_and_disturbance(quick_run):
    summary = json.loads((quick_run / "summary.json").read_text())
    assert summary["meta"]["git_revision"]
    assert summary["meta"]["config"]["seed"] == 0
    for name in CONTROLLERS:
        for regime in ("8 m/s", "12 m/s", "18 m/s"):
            entry = summary["controllers"][name][regime]
            for dist in ("pm_step", "fault", "wind_gust"):
                keys = {"overshoot_pct", "settling_time_s", "itae", "em_real", "em_imag",
                        "em_zeta"}
                assert keys <= set(entry[dist])
        assert "no farm" in summary["controllers"][name]
    # the AVR alone is unstable at the study point: the EM mode has a positive real part
    assert summary["controllers"]["none"]["12 m/s"]["eigen"]["em_real"] > 0


def test_saved_controllers_reload_and_reproduce_the_reported_eigenvalues(quick_run):
    """Reloading controllers.json and redoing the eigen-analysis gives the summary's EM modes."""
    import torch

    from powersys import linearize, modal_analysis, operating_point
    from powersys.objectives import closed_loop_matrix

    saved = json.loads((quick_run / "controllers.json").read_text())
    summary = json.loads((quick_run / "summary.json").read_text())
    op = operating_point(P=0.9, Vt=1.0, wind_speed=12.0)
    plant = linearize(None, op)
    for name in ("CPSS", "ANFIS-PSS", "GA-LL", "ANFIS-GA-LL-TCSC"):
        pss = controller_from_dict(saved[name]["pss"])
        tcsc = controller_from_dict(saved[name]["tcsc"])
        names = list(plant.state_names)
        for prefix, c in (("pss", pss), ("tcsc", tcsc)):
            if c is not None:
                names += [f"{prefix}.{n}" for n in c.state_names]
        with torch.no_grad():
            em = modal_analysis(closed_loop_matrix(plant, pss, tcsc), names).em_eigenvalue
        ref = summary["controllers"][name]["12 m/s"]["eigen"]
        assert float(em.real) == pytest.approx(ref["em_real"], rel=1e-8, abs=1e-10), name
        assert float(em.imag) == pytest.approx(ref["em_imag"], rel=1e-8, abs=1e-10), name
