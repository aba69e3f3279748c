"""powersys.transient: events, the step-size warning and the compiled RK4 step."""

import math
import warnings

import pytest
import torch

import powersys as ps
from powersys.cases import study_smib, two_area
from powersys.grid import GridModel
from powersys.transient import (
    BranchTrip,
    BusFault,
    LoadStep,
    TorqueStep,
    VoltageReferenceStep,
    WindChange,
    simulate_system,
)


def test_compiled_step_equals_the_eager_one():
    """simulate_system(compile=True) on the study SMIB (no farm) through a fault, a torque
    and a voltage-reference step, 0.6 s at 5 ms: the same trajectory as eager to rounding."""
    op = GridModel(study_smib(ps.StudyCase().without_wind())).operating_point()
    events = [BusFault("m", 0.1, 0.2, x=1e-3), TorqueStep("G1", 0.3, 0.05),
              VoltageReferenceStep("G1", 0.4, 0.01)]
    eager = simulate_system(op, events, t_end=0.6, dt=0.005)
    compiled = simulate_system(op, events, t_end=0.6, dt=0.005, compile=True)
    assert torch.allclose(compiled.x, eager.x, rtol=0, atol=1e-11)
    assert (eager["G1.delta"] - eager["G1.delta"][0]).abs().max() > 0.05


def test_compiled_two_area_step_through_a_fault_and_a_trip_equals_the_eager_one():
    """simulate_system(compile=True) on Kundur's two-area system (EXST1) through his fault at
    bus 8 and the trip of a 7-8 circuit, 0.3 s at 1 ms, 3 load levels: the eager trajectory to
    1e-9, in one graph (the compiled step solves buses 7, 8 and 9 with the others eliminated,
    bus 8 active because the run faults it; the trip changes the reduction's constants, which
    are the graph's inputs). About 35 s of cold compilation on this project's machine."""
    model = GridModel(two_area(exciter="exst1"))
    scale = torch.linspace(0.95, 1.05, 3, dtype=torch.float64)[:, None].expand(3, 2)
    op = model.operating_point(model.power_flow(load_scale=scale))
    events = [BusFault("8", 0.1, 0.2), BranchTrip("L7-8a", 0.2)]
    eager = simulate_system(op, events, t_end=0.3, dt=0.001)
    graphs = torch._dynamo.utils.counters["stats"]["unique_graphs"]
    compiled = simulate_system(op, events, t_end=0.3, dt=0.001, compile=True)
    assert torch._dynamo.utils.counters["stats"]["unique_graphs"] == graphs + 1
    assert torch.allclose(compiled.x, eager.x, rtol=0, atol=1e-9)
    assert (eager["G1.delta"] - eager["G1.delta"][0]).abs().max() > 0.2


def test_events_off_the_grid_or_on_missing_devices_are_refused():
    op = GridModel(two_area()).operating_point()
    with pytest.raises(ValueError, match="BusFault.t_on = 0.1005 s is not on the integration"):
        simulate_system(op, [BusFault("8", 0.1005, 0.2)], t_end=0.3, dt=0.01)
    with pytest.raises(KeyError, match="no load 'L99'"):
        simulate_system(op, [LoadStep("L99", 0.1, 1.1)], t_end=0.3, dt=0.01)
    with pytest.raises(KeyError, match="no farm 'W9'"):
        simulate_system(op, [WindChange.step("W9", 0.1, 1.0)], t_end=0.3, dt=0.01)
    with pytest.raises(ValueError, match="acts after t_end"):
        simulate_system(op, [TorqueStep("G1", 0.5, 0.1)], t_end=0.3, dt=0.01)
    with pytest.raises(ValueError, match="generator 'G1' of system .* has no exciter"):
        simulate_system(op, [VoltageReferenceStep("G1", 0.1, 0.01)], t_end=0.3, dt=0.01)
    with pytest.raises(ValueError, match="VoltageReferenceStep.delta must be finite"):
        VoltageReferenceStep("G1", 0.1, math.nan)


def test_a_voltage_reference_step_drives_the_static_exciter_at_ka_over_ta():
    """From the equilibrium, a V_ref step Δ makes the static exciter's field voltage move at
    dE_fd/dt = K_A Δ / T_A (the exciter's equation; V_t cannot jump), so over one short step
    (E_fd(dt) - E_fd(0)) / dt is that rate to O(dt / T_A); the rotor does not move to first
    order, and before the step nothing moves."""
    case = ps.StudyCase().without_wind()
    op = GridModel(study_smib(case)).operating_point()
    dt, step = 1e-5, 1e-3
    res = simulate_system(op, [VoltageReferenceStep("G1", dt, step)], t_end=2 * dt, dt=dt)
    efd = res["G1.exc.Efd"]
    assert efd[1] == efd[0]
    rate = float(efd[2] - efd[1]) / dt
    e = case.exciter
    assert rate == pytest.approx(e.KA * step / e.TA, rel=5 * dt / e.TA)
    assert abs(float(res["G1.delta"][2] - res["G1.delta"][0])) < 1e-9


def test_a_step_beyond_the_fastest_time_constant_warns_and_names_it():
    op = GridModel(two_area(exciter="exst1")).operating_point()
    with pytest.warns(RuntimeWarning, match=r"G1.exc.TA = 0.001 s"):
        simulate_system(op, t_end=0.01, dt=0.005)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate_system(op, t_end=0.002, dt=0.001)


def test_wind_change_profiles():
    step = WindChange.step("W", 1.0, 2.0)
    gust = WindChange.gust("W", 1.0, 4.0, 2.0)
    series = WindChange.series("W", [1.0, 2.0, 4.0], [0.0, 1.0, -1.0])
    assert [step.at(t) for t in (0.99, 1.0, 5.0)] == [0.0, 2.0, 2.0]
    assert [gust.at(t) for t in (0.5, 1.0, 2.0, 3.0, 4.0)] == pytest.approx([0, 0, 4, 0, 0],
                                                                             abs=1e-12)
    assert [series.at(t) for t in (0.0, 1.5, 3.0, 9.0)] == pytest.approx([0, 0.5, 0.0, -1.0])
    with pytest.raises(ValueError, match="must start at a deviation of 0"):
        WindChange.series("W", [0.0, 1.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        WindChange.series("W", [0.0, 0.0], [0.0, 1.0])


def test_a_voltage_collapse_at_an_event_flags_only_its_element():
    """Two load levels of a two-bus system in one batch; a load step to 3.5 times the load
    takes the heavier element beyond the transfer limit of the machine's EMF behind
    X'_d + x = 0.5 pu (its constant-power load, switched to an impedance only below 0.01 pu,
    has no network solution), the other stays within it: the first is flagged and frozen,
    the second runs on."""
    from powersys.system import Bus, ClassicalMachine, Generator, Line, Load, System

    system = System("two", (Bus("a"), Bus("b")), lines=(Line("L", "a", "b", x=0.2),),
                    loads=(Load("D", "b", P=0.5, Q=0.1, V_low=0.01),),
                    generators=(Generator("G", "a", ClassicalMachine(H=5.0),
                                          control="slack"),))
    model = GridModel(system)
    op = model.operating_point(model.power_flow(
        load_scale=torch.tensor([[0.3], [1.0]], dtype=torch.float64)))
    res = simulate_system(op, [LoadStep("D", 0.05, 3.5)], t_end=0.1, dt=0.01)
    assert res.diverged.tolist() == [False, True]
    assert torch.isfinite(res.x).all()
    assert (res["G.omega"][0] - 1.0).abs().max() > 1e-4  # the first one went on


def test_limited_states_are_projected_onto_their_limits():
    """The exciter's field voltage runs into its +6 pu ceiling during a fault: an RK4 step may
    carry the state past it, and the simulator projects it back (as the SMIB simulator does),
    so the state never exceeds the limit and the run equals the SMIB simulator's."""
    case = ps.StudyCase().without_wind()
    op = GridModel(study_smib(case)).operating_point()
    lo, hi = op.model.state_bounds()
    k = op.model.index("G1.exc.Efd")
    assert (float(lo[k]), float(hi[k])) == (case.exciter.Efd_min, case.exciter.Efd_max)
    assert float(hi[op.model.index("TCSC.X")]) == case.tcsc.X_max
    res = simulate_system(op, [BusFault("m", 0.1, 0.2, x=case.network.X_fault)], t_end=0.6,
                          dt=0.005)
    efd = res["G1.exc.Efd"]
    assert float(efd.max()) == case.exciter.Efd_max  # it reached the ceiling, and no further
    ref = ps.simulate(ps.ClosedLoop(ps.operating_point(case, P=0.9, Vt=1.0)),
                      ps.Disturbance(fault_time=0.1, fault_duration=0.1), t_end=0.6, dt=0.005)
    assert torch.allclose(res["G1.delta"], ref["delta"], rtol=0, atol=1e-12)


def test_a_population_of_controllers_runs_against_the_operating_points():
    """Loop parameters of batch (pop, 1) against operating points (n_op,): the run's batch is
    (pop, n_op), each element the run of that controller alone at that operating point."""
    from powersys.signals import Loop, Speed

    case = ps.StudyCase().without_wind()
    K = torch.tensor([[5.0], [40.0]], dtype=torch.float64)
    P = torch.tensor([0.7, 0.9], dtype=torch.float64)[:, None]

    def result(gain):
        ll = ps.LeadLag(K=gain, T1=0.3, T3=0.3, limits=(-0.1, 0.1))
        model = ps.GridModel(study_smib(case), loops=[Loop(ll, Speed("G1"), "TCSC")])
        op = model.operating_point(model.power_flow(P_gen=P))
        return simulate_system(op, [TorqueStep("G1", 0.1, 0.05)], t_end=0.5, dt=0.01)

    batched = result(K)
    assert batched.x.shape[:-2] == (2, 2) and batched.diverged.shape == (2, 2)
    for i in range(2):
        alone = result(K[i, 0])
        assert torch.allclose(batched.x[i], alone.x, rtol=0, atol=1e-12)
