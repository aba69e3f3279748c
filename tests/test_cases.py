"""powersys.cases: the shipped systems against their published load flows and modes."""

import math

import numpy as np
import pytest
import torch

import powersys as ps
from powersys.cases import ieee9, study_smib, two_area
from powersys.grid import GridModel, power_flow
from powersys.linear import linearize_system


def test_ieee9_power_flow_matches_anderson_and_fouad():
    """Anderson & Fouad (2003), Fig. 2.19: the published load flow, given to the printed digits
    (voltages 3 decimals, angles 0.1 deg, MW/Mvar 0.1)."""
    flow = power_flow(ieee9())
    V = {"4": 1.026, "5": 0.996, "6": 1.013, "7": 1.026, "8": 1.016, "9": 1.032}
    theta = {"2": 9.3, "3": 4.7, "4": -2.2, "5": -4.0, "6": -3.7, "7": 3.7, "8": 0.7, "9": 2.0}
    system = ieee9()
    for bus, value in V.items():
        assert float(flow.V[system.bus_index(bus)]) == pytest.approx(value, abs=5e-4)
    for bus, value in theta.items():
        assert math.degrees(float(flow.theta[system.bus_index(bus)])) == pytest.approx(
            value, abs=0.05)
    assert 100 * flow.P_gen.numpy() == pytest.approx([71.6, 163.0, 85.0], abs=0.05)
    assert 100 * flow.Q_gen.numpy() == pytest.approx([27.0, 6.7, -10.9], abs=0.05)


def test_two_area_power_flow_matches_kundur():
    """Kundur (1994), Example 12.6: G3 (the slack) about 719 MW, generator Q about 185 / 235 /
    176 / 202 Mvar, about 400 MW from area 1 to area 2 over the two 7-8 circuits."""
    system = two_area()
    flow = power_flow(system)
    assert 100 * float(flow.P_gen[2]) == pytest.approx(719, abs=1.0)
    assert 100 * flow.Q_gen.numpy() == pytest.approx([185, 235, 176, 202], abs=1.0)
    V = flow.result.voltage
    i7, i8 = system.bus_index("7"), system.bus_index("8")
    line = system.branch("L7-8a")
    y = 1 / complex(line.r, line.x)
    I = (V[i7] - V[i8]) * y + V[i7] * 1j * line.b / 2
    tie = 2 * 100 * float((V[i7] * I.conj()).real)
    assert tie == pytest.approx(400, abs=15)


def _em_modes(system):
    lam = torch.linalg.eigvals(linearize_system(GridModel(system).operating_point()).A).numpy()
    osc = lam[(lam.imag > 0.5) & (lam.imag / (2 * np.pi) < 2.5)]
    return osc[np.argsort(osc.imag)]


def test_two_area_modes_are_kundurs():
    """Kundur's Example 12.6: with constant field voltage an inter-area mode near 0.55 Hz with a
    damping ratio of a few per cent and two local modes near 1.1 Hz damped near 8 %; with the
    high-gain thyristor exciter the inter-area mode becomes unstable. (The book's exact values
    depend on its saturation and load model; the precise external check is ANDES's,
    benchmarks/andes_xcheck.py.)"""
    modes = _em_modes(two_area())
    f, zeta = modes.imag / (2 * np.pi), -modes.real / np.abs(modes)
    assert modes.size == 3
    assert 0.5 < f[0] < 0.6 and 0.01 < zeta[0] < 0.06
    assert np.all((1.0 < f[1:]) & (f[1:] < 1.2)) and np.all((0.06 < zeta[1:]) & (zeta[1:] < 0.1))
    modes_exc = _em_modes(two_area(exciter="exst1"))
    assert modes_exc[0].real > 0  # the inter-area mode, unstable without a PSS


def test_two_area_mode_shapes_are_kundurs():
    """Kundur's mode shapes (Example 12.6): in the inter-area mode G1, G2 swing
    against G3, G4; in the two local modes G1 against G2 and G3 against G4."""
    import warnings

    import powersys as ps
    from powersys.modeshapes import classify_modes

    system = two_area()
    lin = linearize_system(GridModel(system).operating_point())
    with warnings.catch_warnings():  # the double zero of the angle and speed references
        warnings.simplefilter("ignore", RuntimeWarning)
        res = ps.modal_analysis(lin.A, lin.state_names,
                                em_states=[n for n in lin.state_names if n.endswith("omega")])
    areas = {g.name: system.buses[system.bus_index(g.bus)].area for g in system.generators}
    infos = sorted(classify_modes(res, areas=areas), key=lambda m: m.frequency_hz)
    groups = [{frozenset(m.group_a), frozenset(m.group_b)} for m in infos]
    assert [m.kind for m in infos] == ["inter-area", "local", "local"]
    assert groups[0] == {frozenset({"G1", "G2"}), frozenset({"G3", "G4"})}
    assert {frozenset({"G1"}), frozenset({"G2"})} in groups[1:]
    assert {frozenset({"G3"}), frozenset({"G4"})} in groups[1:]


def _transfer_reactance(model, status=None) -> float:
    """The series reactance between buses m and B of ``model``'s network with every other bus
    but t eliminated (Kron), from the complex admittance matrix."""
    Y = model.admittance(status=status)
    names = model.system.bus_names
    keep = [names.index(b) for b in ("m", "B")]
    drop = [i for i in range(len(names)) if i not in keep and names[i] != "t"]
    t = names.index("t")
    keep_t = keep + [t]
    Yr = (Y[keep_t][:, keep_t] - Y[keep_t][:, drop] @ torch.linalg.solve(
        Y[drop][:, drop], Y[drop][:, keep_t]))
    return float((1.0 / (-Yr[0, 1])).imag)


def test_the_double_circuit_smib_is_the_study_smib_until_a_circuit_trips():
    """study_smib(double_circuit=True): with both circuits in service the same equilibrium and
    modes as the single line (to rounding); the m-B reactance with the TCSC at X_0 is
    XL - X_0 before the trip and XL (1 + (1 - s)) - X_0 after one circuit trips (closed
    forms of series and parallel reactances)."""
    case = ps.StudyCase()
    XL, X0, s = case.network.XL, case.tcsc.X0, 0.7
    one = ps.GridModel(study_smib(case))
    two = ps.GridModel(study_smib(case, double_circuit=True, tcsc_section=s))
    assert two.system.bus_names == ("t", "m", "B", "n")
    op1, op2 = one.operating_point(), two.operating_point()
    assert op2.state("G1.delta").item() == pytest.approx(op1.state("G1.delta").item(),
                                                         rel=1e-12)
    lam1 = torch.linalg.eigvals(ps.linearize_system(op1).A.detach())
    lam2 = torch.linalg.eigvals(ps.linearize_system(op2).A.detach())
    key = lambda z: (round(z.real, 6), round(z.imag, 6))  # noqa: E731
    for a, b in zip(sorted(lam1.tolist(), key=key), sorted(lam2.tolist(), key=key),
                    strict=True):
        assert abs(a - b) <= 1e-9 * max(abs(a), 1.0)
    assert _transfer_reactance(two) == pytest.approx(XL - X0, rel=1e-12)
    status = two.br_status.clone()
    status[two.branch_names.index("Ln2")] = 0.0
    assert _transfer_reactance(two, status) == pytest.approx(XL * (2 - s) - X0, rel=1e-12)


def test_the_double_circuit_smib_refuses_a_section_the_tcsc_would_turn_capacitive():
    case = ps.StudyCase()  # X_max 0.3 pu, XL 0.5 pu: the section must exceed 0.6 of XL
    with pytest.raises(ValueError, match="tcsc_section = 0.5 leaves the TCSC's section"):
        study_smib(case, double_circuit=True, tcsc_section=0.5)
    with pytest.raises(ValueError, match="tcsc_section must be in"):
        study_smib(case, double_circuit=True, tcsc_section=1.0)
    with pytest.raises(ps.params.ParameterTypeError, match="double_circuit must be a bool"):
        study_smib(case, double_circuit=1)
