"""powersys.system: the network-general description, its validation and its dict/JSON form."""

import json
import math
from dataclasses import replace

import pytest

from powersys.cases import ieee9, study_smib, two_area
from powersys.grid import GridModel
from powersys.loadflow import LoadFlowError
from powersys.params import ParameterTypeError
from powersys.system import (
    EXST1,
    GENROU,
    Bus,
    ClassicalMachine,
    Generator,
    InfiniteBus,
    Line,
    Load,
    System,
    SystemError_,
    Transformer,
)


def _two_bus(**changes) -> System:
    base = dict(name="two", buses=(Bus("a"), Bus("b")), lines=(Line("L", "a", "b", x=0.2),),
                loads=(Load("D", "b", P=0.5, Q=0.1),),
                generators=(Generator("G", "a", ClassicalMachine(), control="slack"),))
    base.update(changes)
    return System(**base)


@pytest.mark.parametrize("factory", [two_area, ieee9, study_smib,
                                     lambda: two_area(exciter="exst1", machine="one_axis")])
def test_dict_and_json_round_trip(factory, tmp_path):
    system = factory()
    assert System.from_dict(system.to_dict()) == system
    path = tmp_path / "case.json"
    system.to_json(path)
    assert System.from_json(path) == system
    assert System.from_json(path.read_text()) == system
    json.loads(path.read_text())  # plain JSON


def test_a_dict_with_an_unknown_key_is_refused_naming_it():
    data = _two_bus().to_dict()
    data["lines"][0]["reactance"] = 0.1
    with pytest.raises(ValueError, match="Line 'L': unknown keys \\['reactance'\\]"):
        System.from_dict(data)
    data = _two_bus().to_dict()
    data["generators"][0]["machine"]["model"] = "genrou2"
    with pytest.raises(ValueError, match="Generator 'G': machine: unknown model 'genrou2'"):
        System.from_dict(data)


def test_islanded_bus_is_refused_naming_it():
    with pytest.raises(SystemError_, match=r"bus\(es\) \['b'\] have no in-service path"):
        _two_bus(lines=(Line("L", "a", "b", x=0.2, in_service=False),))
    system = two_area()
    system.with_branch_status("L7-8a", False)  # one tie circuit out: still connected
    with pytest.raises(SystemError_, match="islanded"):
        system.with_branch_status("T1", False)


def test_no_slack_is_refused():
    with pytest.raises(SystemError_, match="has no slack"):
        _two_bus(generators=(Generator("G", "a", ClassicalMachine(), control="PV"),))


def test_negative_or_zero_reactance_is_refused_naming_the_branch():
    with pytest.raises(ValueError, match="Line 'L': x must be a positive reactance"):
        Line("L", "a", "b", x=-0.1)
    with pytest.raises(ValueError, match="Transformer 'T': x must be a positive reactance"):
        Transformer("T", "a", "b", x=0.0)


def test_device_on_a_missing_bus_is_refused_naming_both():
    with pytest.raises(SystemError_, match="load 'D' is on a missing bus 'zz'"):
        _two_bus(loads=(Load("D", "zz", P=0.5),))
    with pytest.raises(SystemError_, match="line 'L2' connects to a missing bus 'c'"):
        _two_bus(lines=(Line("L", "a", "b", x=0.2), Line("L2", "b", "c", x=0.1)))


def test_duplicate_names_and_wrong_types_are_refused():
    with pytest.raises(SystemError_, match="duplicate buses names \\['a'\\]"):
        _two_bus(buses=(Bus("a"), Bus("a"), Bus("b")))
    with pytest.raises(ParameterTypeError, match="System.lines must hold Line"):
        _two_bus(lines=(Bus("x"),))
    with pytest.raises(ParameterTypeError, match="Line.x must be a real number"):
        Line("L", "a", "b", x="0.2")
    with pytest.raises(ValueError, match="Line.r must be a finite real number"):
        Line("L", "a", "b", r=math.nan)


def test_infinite_bus_cannot_share_its_bus():
    with pytest.raises(SystemError_, match="infinite bus 'I'.*share bus 'a'"):
        _two_bus(infinite_buses=(InfiniteBus("I", "a"),))


def test_element_validation_names_the_element():
    with pytest.raises(ValueError, match="GENROU: Xd_pp .* must equal Xq_pp"):
        GENROU(Xq_pp=0.2)
    with pytest.raises(ValueError, match="GENROU reactances must satisfy"):
        GENROU(Xd_p=2.0)
    with pytest.raises(ValueError, match="EXST1: VR_min .* must be finite and below VR_max"):
        EXST1(VR_min=5.0, VR_max=1.0)
    with pytest.raises(ValueError, match="Load 'D': p_mix must sum to 1"):
        Load("D", "b", p_mix=(0.5, 0.2, 0.2))
    with pytest.raises(ValueError, match="Generator 'G': a classical machine .* no exciter"):
        Generator("G", "a", ClassicalMachine(), exciter=EXST1())
    with pytest.raises(ValueError, match="Generator 'G': Q_min .* must be below Q_max"):
        Generator("G", "a", Q_min=1.0, Q_max=0.5)
    with pytest.raises(ValueError, match="Generator.control must be one of"):
        Generator("G", "a", control="PX")


def test_a_load_flow_that_cannot_converge_names_the_bus():
    with pytest.raises(LoadFlowError, match="system 'two' did not converge.*at bus 'b'"):
        GridModel(_two_bus(loads=(Load("D", "b", P=5.0, Q=1.0),))).power_flow()


def test_reactive_limit_is_enforced_in_the_system_power_flow():
    """G2 of the 9-bus system held to Q <= 0: it leaves its voltage set point."""
    system = ieee9()
    gens = tuple(replace(g, Q_max=0.0) if g.name == "G2" else g for g in system.generators)
    flow = GridModel(replace(system, generators=gens)).power_flow()
    assert float(flow.Q_gen[1]) == pytest.approx(0.0, abs=1e-9)
    assert float(flow.V[system.bus_index("2")]) < 1.025
    assert bool(flow.result.at_limit[system.bus_index("2")])


def test_two_generators_on_one_bus_keep_their_own_set_points():
    """Two PV generators on one bus deliver their own P (the bus's reactive output shared by
    rating); a slack and a PV generator on one bus: the PV one its P, the slack the rest."""
    sys9 = ieee9()
    g2 = sys9.generator("G2")
    twin = replace(g2, name="G2b", P=0.3, S_rated_mva=300.0)
    gens = tuple(replace(g, P=1.33) if g.name == "G2" else g for g in sys9.generators) + (twin,)
    flow = GridModel(replace(sys9, generators=gens)).power_flow()
    ref = GridModel(sys9).power_flow()
    assert flow.P_gen[1] == pytest.approx(1.33, abs=1e-12)
    assert flow.P_gen[3] == pytest.approx(0.3, abs=1e-12)
    total_q = float(flow.Q_gen[1] + flow.Q_gen[3])
    assert total_q == pytest.approx(float(ref.Q_gen[1]), abs=1e-9)  # the same bus output
    assert float(flow.Q_gen[3]) == pytest.approx(total_q * 300 / 400, rel=1e-12)
    with pytest.raises(SystemError_, match="'G1' and 'G1b' hold bus '1' at different voltages"):
        replace(sys9, generators=sys9.generators + (replace(g2, name="G1b", bus="1"),))
    twin_slack_bus = replace(g2, name="G1b", bus="1", P=0.2, V=1.04)
    flow = GridModel(replace(sys9, generators=sys9.generators + (twin_slack_bus,))).power_flow()
    assert flow.P_gen[3] == pytest.approx(0.2, abs=1e-12)
    assert float(flow.P_gen[0] + flow.P_gen[3]) == pytest.approx(float(ref.P_gen[0]), abs=1e-9)


def test_from_json_refuses_what_is_not_a_description(tmp_path):
    """A bounded read: /dev/zero and an over-large file are refused without reading them
    whole; bad bytes or text name the problem; a byte-order mark (as Notepad writes) is fine."""
    with pytest.raises(ValueError, match="too large for a system description"):
        System.from_json("/dev/zero")
    bad = tmp_path / "bad.json"
    bad.write_bytes(b"\xff\xfe{")
    with pytest.raises(ValueError, match="not UTF-8 text"):
        System.from_json(bad)
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(ValueError, match="not a JSON system description"):
        System.from_json(bad)
    good = tmp_path / "good.json"
    good.write_bytes(b"\xef\xbb\xbf" + ieee9().to_json().encode())
    assert System.from_json(good) == ieee9()
