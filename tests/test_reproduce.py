"""The one-command reproduction runs end to end (quick mode) and writes every promised file."""

import json
import math

import pytest

from experiments import reproduce
from experiments.config import CONTROLLERS, StudyConfig
from powersys.controllers import controller_from_dict

EXPECTED = ["summary.json", "table2_eigenvalues.json", "table3_parameters.json",
            "table4_time_domain.json", "table4_time_domain.csv", "table4_cct.json",
            "robustness.json", "farm_types.json", "controllers.json", "modal_tables.txt",
            "report.md",
            "fig7_membership.png", "fig7b_membership_anfis_pss.png", "fig8_speed_deviation.png",
            "fig9_rotor_angle.png", "fig_fault_speed_deviation.png", "fig_s_plane.png",
            "fig_root_locus.png", "fig_ga_convergence.png", "fig_wind_power_curve.png",
            "fig_robustness.png", "refinement.json", "fig_refinement.png", "fig_end_to_end.png",
            "turbulence.json", "turbulence.md", "fig_turbulence.png", "heldout.json",
            "heldout.md", "fig_heldout.png", "tcsc_signals.json", "swing_sweep.json",
            "fig_swing_sweep.png"]
#: the rows beyond the paper's: the baselines and ablations (one of the last two parallel rows,
#: whichever of the GA and the end-to-end design lost on the validation scenarios)
EXTRA_ROWS = ["CPSS (Kundur)", "GA-LL (robust)", "ANFIS-PSS (linearised)",
              "GA-LL + linearised ANFIS", "ANFIS-GA-LL-TCSC (exact dω/dt)"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert reproduce.main(["--quick", "--out", str(out)]) == 0
    return out


def test_quick_run_writes_every_file_and_nothing_else(quick_run):
    written = sorted(p.name for p in quick_run.iterdir())
    assert written == sorted(EXPECTED)


def test_summary_has_every_controller_regime_and_disturbance(quick_run):
    summary = json.loads((quick_run / "summary.json").read_text())
    assert summary["meta"]["git_revision"]
    assert summary["meta"]["config"]["seed"] == 0
    rows = [n for n in summary["controllers"] if n not in CONTROLLERS]
    assert set(EXTRA_ROWS) <= set(rows) and len(rows) == len(EXTRA_ROWS) + 1
    assert set(rows) - set(EXTRA_ROWS) in ({"ANFIS-GA-LL-TCSC (GA)"},
                                           {"ANFIS-GA-LL-TCSC (end-to-end)"})
    for name in summary["controllers"]:
        for regime in ("8 m/s", "12 m/s", "18 m/s"):
            entry = summary["controllers"][name][regime]
            for dist in ("pm_step", "fault", "wind_gust"):
                keys = {"ddelta_overshoot_pct", "ddelta_settling_s", "domega_backswing_pct",
                        "domega_settling_s", "first_swing_ddelta_deg", "max_abs_domega", "itae",
                        "diverged", "unstable", "settled_at_end"}
                assert keys <= set(entry[dist])
            assert {"swing", "zeta_min_em", "zeta_min_all"} <= set(entry["eigen"])
            assert "cct_s" in entry
        assert "no farm" in summary["controllers"][name]
    # the AVR alone is unstable at the study point: the swing mode has a positive real part
    none = summary["controllers"]["none"]["12 m/s"]
    assert none["eigen"]["swing"]["real"] > 0
    # ... so every time-domain column is "unstable" (null in the JSON), and it has no CCT
    for dist in ("pm_step", "fault", "wind_gust"):
        assert none[dist]["unstable"]
        assert none[dist]["ddelta_settling_s"] is None and none[dist]["itae"] is None
    assert none["cct_s"] is None


def test_farm_types_cover_every_controller_and_regime(quick_run):
    farms = json.loads((quick_run / "farm_types.json").read_text())
    assert sorted(farms) == sorted(StudyConfig.quick_mode().farm_variants)
    for farm in farms.values():
        for name in CONTROLLERS:
            for regime in ("8 m/s", "12 m/s", "18 m/s"):
                assert {"pm_step", "fault", "wind_gust"} <= set(farm["scores"][name][regime])
                assert "swing" in farm["eigen"][name][regime]
                assert "cct_s" in farm["cct"][name][regime]
            assert "worst_swing_zeta" in farm["sweep"][name]


def test_tuning_records_say_what_the_refinement_and_the_training_did(quick_run):
    params = json.loads((quick_run / "table3_parameters.json").read_text())
    for name in ("CPSS", "GA-LL", "GA-LL (robust)"):
        entry = params[name]
        assert entry["method"].startswith("lbfgs")
        assert entry["J_refined"] <= entry["J_ga"]  # refinement never returns worse
        assert entry["improvement"] == pytest.approx(entry["J_ga"] - entry["J_refined"])
        assert entry["refine_evaluations"] >= entry["refine_gradients"] >= 1
    for name in ("ANFIS-PSS", "ANFIS-GA-LL-TCSC"):
        training = params[name]["end_to_end"]
        assert training["val_loss"][0] == 1.0 and training["val_best"] <= 1.0
    choice = params["ANFIS-GA-LL-TCSC"]["comparison"]
    assert choice["chosen"] == min(choice["validation_itae_vs_ga_ll"],
                                   key=choice["validation_itae_vs_ga_ll"].get)
    study = json.loads((quick_run / "refinement.json").read_text())
    for label, entry in study["objectives"].items():
        assert entry["n_seeds"] == StudyConfig.quick_mode().refine_study_seeds
        for run in entry["seeds"]:
            # at equal cost: the refinement never spends more than the GA it replaces
            assert run["ga_refine"]["cost"] <= run["ga_alone"]["cost"] + 1e-9, label
            assert run["ga_refine"]["fun"] <= run["ga_refine"]["fun_short_ga"], label


def test_every_time_is_measured_from_the_disturbance(quick_run):
    """Settling times are times after the onset (1 s), so they never exceed t_end - onset."""
    summary = json.loads((quick_run / "summary.json").read_text())
    t_end = summary["meta"]["config"]["t_end"]
    for name in CONTROLLERS:
        for regime in ("8 m/s", "12 m/s", "18 m/s"):
            for dist in ("pm_step", "fault", "wind_gust"):
                e = summary["controllers"][name][regime][dist]
                for key in ("ddelta_settling_s", "domega_settling_s", "first_swing_time_s"):
                    if e[key] is not None:
                        assert 0.0 <= e[key] <= t_end - 1.0, (name, regime, dist, key)


def test_saved_controllers_reload_and_reproduce_the_reported_eigenvalues(quick_run):
    """Reloading controllers.json and redoing the eigen-analysis gives the summary's EM modes."""
    import torch

    from powersys import linearize, operating_point
    from powersys.objectives import closed_loop_matrix
    from powersys.tracking import track_swing_mode

    saved = json.loads((quick_run / "controllers.json").read_text())
    summary = json.loads((quick_run / "summary.json").read_text())
    op = operating_point(P=0.9, Vt=1.0, wind_speed=12.0)
    plant = linearize(None, op)
    for name in ("CPSS", "ANFIS-PSS", "GA-LL", "ANFIS-GA-LL-TCSC"):
        pss = controller_from_dict(saved[name]["pss"])
        tcsc = controller_from_dict(saved[name]["tcsc"])
        swing = track_swing_mode(plant, pss=pss, tcsc=tcsc)
        with torch.no_grad():
            eigs = torch.linalg.eigvals(closed_loop_matrix(plant, pss, tcsc))
        ref = summary["controllers"][name]["12 m/s"]["eigen"]["swing"]
        lam = complex(swing.eigenvalue)
        assert lam.real == pytest.approx(ref["real"], rel=1e-8, abs=1e-10), name
        assert lam.imag == pytest.approx(ref["imag"], rel=1e-8, abs=1e-10), name
        # the tracked mode is an eigenvalue of the reloaded closed loop
        assert float((eigs - lam).abs().min()) < 1e-8, name


def test_git_revision_ignores_stale_results_but_not_code(tmp_path):
    """A previous run's uncommitted results/ are outputs; a changed source file is a change."""
    import subprocess

    from experiments.report import git_revision

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "summary.json").write_text("{}")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    clean = git_revision(tmp_path)
    assert len(clean) == 40 and not clean.endswith("+dirty")
    (tmp_path / "results" / "summary.json").write_text('{"new": 1}')
    assert git_revision(tmp_path) == clean
    (tmp_path / "code.py").write_text("x = 2\n")
    assert git_revision(tmp_path) == clean + "+dirty"


def test_turbulence_monte_carlo_has_every_main_controller_and_regime(quick_run):
    """The turbulent-wind Monte Carlo: each main controller at each regime, every metric's
    median inside its 5-95 % band, the turbulence intensity that of IEC class B's normal model
    (I_ref (0.75 V + 5.6) / V)."""
    from experiments.turbulence import CONTROLLERS as TURB_CONTROLLERS
    from experiments.turbulence import METRICS

    study = json.loads((quick_run / "turbulence.json").read_text())
    assert list(study["results"]) == list(TURB_CONTROLLERS)
    for t in study["turbulence"].values():
        assert t["ti"] == pytest.approx(0.14 * (0.75 * t["v_mean"] + 5.6) / t["v_mean"])
    for rows in study["results"].values():
        assert list(rows) == list(study["turbulence"])
        for r in rows.values():
            assert 0 <= r["diverged"] <= study["config"]["seeds"]
            for key in METRICS:
                s = r[key]
                if s["n"]:
                    assert s["q05"] <= s["median"] <= s["q95"]



def test_heldout_family_ranks_every_main_controller_on_every_cell(quick_run):
    """The held-out test family: every main controller and both TCSC signal rows on the four
    disturbances at every regime; the mean ranks recomputed from the JSON's cells (ITAE of Δω,
    a lost run last; with the turbulence cells by median rms Δω for the main six) equal the
    stored ones, and the ranks of n controllers average (n + 1) / 2 (ranks are a permutation
    in every cell)."""
    from experiments.heldout import SCENARIOS, mean_ranks
    from experiments.tcsc_signals import SIGNALS
    from experiments.turbulence import CONTROLLERS as MAIN

    study = json.loads((quick_run / "heldout.json").read_text())
    turb = json.loads((quick_run / "turbulence.json").read_text())
    results, ranking = study["results"], study["ranking"]
    every = [*MAIN, *SIGNALS]
    assert list(results) == every
    regimes = [f"{v:g} m/s" for v in study["config"]["wind_speeds"]]
    cells = [{n: results[n][s][r]["itae"] for n in every} for s in SCENARIOS for r in regimes]
    assert ranking["cells"] == len(cells) == 4 * len(regimes)
    with_turb = [{n: c[n] for n in MAIN} for c in cells]
    with_turb += [{n: turb["results"][n][r]["domega_rms_e4"]["median"] for n in MAIN}
                  for r in regimes]
    for key, ref, names in (("held_out", mean_ranks(cells), every),
                            ("held_out_turbulence", mean_ranks(with_turb), MAIN)):
        assert set(ranking[key]) == set(names)
        for n in names:
            assert ranking[key][n] == pytest.approx(ref[n], abs=1e-12)
        k = len(names)
        assert sum(ranking[key].values()) / k == pytest.approx((k + 1) / 2)
    assert set(ranking["table4"]) == set(every)
    step = study["config"]["cct_dt_fault"]
    for n_ in every:
        for r in regimes:
            c = results[n_]["n1_cct"][r]
            lo, hi = c["bracket"]
            if c["stable_at_upper"] or c["unstable_at_rest"]:
                continue
            assert 0.0 <= lo < hi <= lo + step + 1e-12
            assert lo <= c["cct_s"] <= hi
    for n_ in every:
        for s in SCENARIOS:
            for r in regimes:
                e = results[n_][s][r]
                assert e["lost"] or e["itae"] > 0.0


def test_tcsc_signal_rows_reproduce_their_damping_and_the_study_ga_ll(quick_run):
    """tcsc_signals.json: each tuned row's ζ_min recomputed from its stored parameters on the
    general model (its loop rebuilt from the JSON) equals the stored one; the study's GA-LL
    run through the general model's simulator scores Table 4's ITAE of Δω as the SMIB
    simulator did (table4_time_domain.json) to 1e-6 relative."""
    import torch

    from experiments import tcsc_signals as ts

    cfg = StudyConfig.quick_mode()
    rows = json.loads((quick_run / "tcsc_signals.json").read_text())
    system, flow = ts.study_flows(cfg)
    for name, signal in ts.SIGNALS.items():
        x = torch.tensor([rows[name][n] for n in ts.NAMES], dtype=torch.float64)
        zeta = ts.zeta_min(system, flow, [ts.tcsc_loop(ts.leadlag(x, cfg), signal)])
        assert zeta == pytest.approx(rows[name]["zeta_min"], rel=1e-9, abs=1e-12)
    table4 = json.loads((quick_run / "table4_time_domain.json").read_text())
    for regime, entries in rows["GA-LL"]["table4"].items():
        for d, e in entries.items():
            ref = table4["GA-LL"][regime][d]
            if not (e["lost"] or ref["unstable"]):
                assert e["itae"] == pytest.approx(ref["itae"], rel=1e-6)


def test_swing_sweep_modes_are_closed_loop_eigenvalues_and_anchored_on_table2s(quick_run):
    """swing_sweep.json: at every point the followed swing mode is an eigenvalue of the closed
    loop (recomputed from the plant and the stored controllers, to 1e-9), and at the anchor
    point it is the loop-gain continuation's (Table 2's tracking), so no switch is marked there."""
    import torch

    import powersys as ps
    from experiments.report import load_controllers
    from powersys.linear import close_loop

    cfg = StudyConfig.quick_mode()
    sweep = json.loads((quick_run / "swing_sweep.json").read_text())
    ctrls = {n: (c["pss"], c["tcsc"])
             for n, c in load_controllers(quick_run / "controllers.json").items()}
    v = torch.tensor(sweep["wind"], dtype=torch.float64)
    plant = ps.linearize(None, ps.operating_point(None, P=cfg.P, Vt=cfg.Vt, wind_speed=v))
    anchor = sweep["wind"].index(sweep["anchor_m_s"])
    for name, (pss, tcsc) in ctrls.items():
        e = sweep[name]
        lam = torch.linalg.eigvals(close_loop(plant, pss, tcsc).A.detach())
        for k in range(len(v)):
            z = complex(e["real"][k], e["imag"][k])
            assert float((lam[k] - z).abs().min()) <= 1e-9 * max(abs(z), 1.0)
        assert not e["branch_switch"][anchor]
        assert e["zeta"][anchor] == pytest.approx(e["gain_zeta"][anchor], abs=1e-12)


def test_seed_zero_of_the_seed_study_is_the_studys_design(quick_run):
    """experiments.seeds re-runs the design pipeline per seed: seed 0 gives the study's own
    designs, so their held-out ITAEs equal heldout.json's (to rounding), and the spread of one
    seed is that seed's ranks."""
    from experiments.heldout import HeldOutConfig
    from experiments.seeds import seed_study

    study = seed_study(StudyConfig.quick_mode(), HeldOutConfig.quick(), seeds=1)
    held = json.loads((quick_run / "heldout.json").read_text())["results"]
    row = study["per_seed"]["0"]
    for cell, values in row["itae"].items():
        scenario, regime = cell.split(" @ ")
        for name, value in values.items():
            ref = held[name][scenario][regime]["itae"]  # null in the JSON for a lost run
            if ref is None:
                assert math.isnan(value)
            else:
                assert value == pytest.approx(ref, rel=1e-9, abs=1e-15)
    for name, e in study["spread"].items():
        assert e["rank_min"] == e["rank_median"] == e["rank_max"] == row["ranks"][name]
