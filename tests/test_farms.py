"""powersys.farms: the study's wind farms (type-3, legacy constant-power, fixed-speed SCIG) as
devices of the general network, against the SMIB model that the study runs on (docs/model.md
sections 4, 4b, 4c)."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize
import torch

import powersys as ps
from powersys.cases import study_smib, two_area
from powersys.grid import GridModel
from powersys.linear import linearize_system
from powersys.system import FarmSite


def _match(a, b):
    cost = np.abs(a[:, None] - b[None, :])
    r, c = scipy.optimize.linear_sum_assignment(cost)
    return (np.abs(a[r] - b[c]) / np.maximum(np.abs(b[c]), 1.0)).max()


FARMS = {"type3": ps.WindFarm(), "legacy": ps.WindFarm(grid_side=False),
         "scig": ps.SCIGFarm()}


@pytest.mark.parametrize("wind_speed", [8.0, 12.0, 18.0])
@pytest.mark.parametrize("kind", sorted(FARMS))
def test_smib_with_each_farm_equals_the_smib_model(kind, wind_speed):
    """The study case with each farm at bus m in the three wind regimes: the general model's
    equilibrium (named states, the farm's included) and eigenvalues equal the SMIB model's, to
    rounding (different network solves)."""
    case = replace(ps.StudyCase(), wind=FARMS[kind])
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0, wind_speed=wind_speed)
    model = GridModel(study_smib(case, wind_speed=wind_speed))
    op = model.operating_point()
    names = {"delta": "G1.delta", "omega": "G1.omega", "Eq_p": "G1.Eq_p", "Efd": "G1.exc.Efd",
             "X_tcsc": "TCSC.X"}
    loop = ps.ClosedLoop(op_smib)
    for k, name in enumerate(loop.state_names):
        ours = names.get(name, name.replace("wind.", "W1."))
        assert float(op.state(ours)) == pytest.approx(float(op_smib.x0[k]), rel=1e-11, abs=1e-11)
    lam_smib = torch.linalg.eigvals(ps.linearize(None, op_smib).A).numpy()
    lam = torch.linalg.eigvals(linearize_system(op).A).numpy()
    assert lam.size == lam_smib.size
    assert _match(lam, lam_smib) < 1e-9


def test_smib_with_the_farm_simulates_as_the_smib_model():
    """A +5 % torque step, 1 s at 5 ms: the same trajectories (rotor angle and the farm's
    rotor speed) as the SMIB simulator, to the two network solves' tolerances."""
    case = ps.StudyCase()
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0, wind_speed=12.0)
    ref = ps.simulate(ps.ClosedLoop(op_smib), ps.Disturbance(pm_step=0.045, pm_time=0.1),
                      t_end=1.0, dt=0.005)
    op = GridModel(study_smib(case)).operating_point()
    res = ps.simulate_system(op, [ps.transient.TorqueStep("G1", 0.1, 0.045)], t_end=1.0,
                             dt=0.005)
    assert torch.allclose(res["G1.delta"], ref["delta"], rtol=0, atol=1e-8)
    assert torch.allclose(res["W1.omega_r"], ref["wind.omega_r"], rtol=0, atol=1e-8)
    assert (res["W1.I_q"] - res["W1.I_q"][0]).abs().max() > 1e-4  # the farm's voltage control


def test_a_farm_on_the_two_area_system():
    """A 300 MW farm at bus 6 (area 1): the power flow injects its steady output, the
    equilibrium holds, and its power delivered at the solution equals that injection."""
    farm = replace(ps.StudyCase().wind, S_rated=3.0)
    system = replace(two_area(), farms=(FarmSite("W6", "6", farm, wind_speed=11.0),))
    model = GridModel(system)
    flow = model.power_flow()
    P_w = float(ps.wind.equilibrium(farm, torch.tensor(11.0, dtype=torch.float64))["P_w"])
    op = model.operating_point(flow)
    _, aux = model.rates(op.x0, op, v_guess=op.V0)
    assert float(aux["P_farm"][0]) == pytest.approx(3.0 * P_w, rel=1e-12)
    assert float(flow.P_gen[2]) < float(power_flow_without_farm()[2])  # the slack gives less


def power_flow_without_farm():
    return GridModel(two_area()).power_flow().P_gen


def test_a_scig_farm_on_the_two_area_system_settles_its_voltage_dependence():
    """The SCIG farm's steady output depends on its bus voltage: the power flow repeats until
    the farm's output at the solved voltage is the one injected, and the equilibrium holds."""
    farm = replace(ps.SCIGFarm(), S_rated=2.0)
    system = replace(two_area(), farms=(FarmSite("S6", "6", farm, wind_speed=13.0),))
    model = GridModel(system)
    flow = model.power_flow()
    V6 = flow.V[system.bus_index("6")]
    eq = ps.scig.equilibrium(farm, torch.tensor(13.0, dtype=torch.float64), V6)
    op = model.operating_point(flow)
    _, aux = model.rates(op.x0, op, v_guess=op.V0)
    assert float(aux["P_farm"][0]) == pytest.approx(2.0 * float(eq["P_w"]), rel=1e-10)
    assert float(aux["Q_farm"][0]) == pytest.approx(2.0 * float(eq["Q_w"]), rel=1e-10)


@pytest.mark.parametrize("kind", sorted(FARMS))
def test_a_wind_gust_simulates_as_the_smib_model(kind):
    """A 3 m/s (1 - cos) gust of 2 s on each farm at 12 m/s, 3 s at 5 ms: the general model's
    trajectories equal the SMIB simulator's (its Disturbance gust), the farms' wind-dependent
    factors evaluated at every stage."""
    case = replace(ps.StudyCase(), wind=FARMS[kind])
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0, wind_speed=12.0)
    ref = ps.simulate(ps.ClosedLoop(op_smib), ps.Disturbance(gust_amplitude=3.0, gust_time=0.5,
                                                             gust_duration=2.0),
                      t_end=3.0, dt=0.005)
    op = GridModel(study_smib(case)).operating_point()
    res = ps.simulate_system(op, [ps.transient.WindChange.gust("W1", 0.5, 3.0, 2.0)],
                             t_end=3.0, dt=0.005)
    assert torch.allclose(res["G1.delta"], ref["delta"], rtol=0, atol=1e-8)
    assert (res["G1.delta"] - res["G1.delta"][0]).abs().max() > 1e-3  # the gust moved it
