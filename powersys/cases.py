"""Shipped systems: Kundur's two-area system, the WSCC/IEEE 9-bus system and the study SMIB.

Every number is the source's (docs/network.md section 7 lists them with their sources):

* :func:`two_area` — Kundur (1994), Example 12.6 and Fig. E12.8 (§12.8): 11 buses, four 900 MVA
  machines, 230 kV lines, loads and shunt capacitors at buses 7 and 9, 60 Hz, on a 100 MVA base.
* :func:`ieee9` — Anderson & Fouad (2003), *Power System Control and Stability*, Fig. 2.18 and
  Table 2.1 (the WSCC 3-machine, 9-bus system; also Sauer & Pai 1998, §7.9), on 100 MVA.
* :func:`study_smib` — the study's single machine against an infinite bus, built from a
  :class:`powersys.params.StudyCase` (Kundur Example 12.3; docs/model.md section 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from .params import (
    ParameterTypeError,
    StudyCase,
    check_wind_speed,
    finite_real,
    real_in_range,
)
from .system import (
    EXST1,
    GENROU,
    TGOV1,
    Bus,
    ClassicalMachine,
    FarmSite,
    Generator,
    InfiniteBus,
    Line,
    Load,
    OneAxisMachine,
    Shunt,
    StaticExciter,
    System,
    TCSCDevice,
    Transformer,
)

__all__ = ["two_area", "ieee9", "study_smib", "KUNDUR_GENROU", "KUNDUR_EXST1"]

#: Kundur's two-area machine data (Example 12.6) on the machine's 900 MVA base; ``H`` is that of
#: G1/G2 (G3/G4: 6.175 s). The book's saturation (A_sat 0.015, B_sat 9.6, ψ_T1 0.9) is left out.
KUNDUR_GENROU = GENROU(H=6.5, D=0.0, Ra=0.0025, Xl=0.2, Xd=1.8, Xq=1.7, Xd_p=0.3, Xq_p=0.55,
                       Xd_pp=0.25, Xq_pp=0.25, Td0_p=8.0, Tq0_p=0.4, Td0_pp=0.03, Tq0_pp=0.05)
#: The book's thyristor exciter with high transient gain (Example 12.6, case b): K_A 200,
#: T_R 0.01 s, no transient gain reduction (T_B = T_C) and no rate feedback; the book gives no
#: regulator lag, which EXST1 needs: ``T_A`` = 0.001 s puts its pole far beyond the study's band.
KUNDUR_EXST1 = EXST1(TR=0.01, KA=200.0, TA=0.001, TB=1.0, TC=1.0, VI_min=-99.0, VI_max=99.0,
                     VR_min=-99.0, VR_max=99.0, KC=0.0, KF=0.0, TF=1.0)

#: the 230 kV line data per km on 100 MVA (Kundur Example 12.6)
_R_KM, _X_KM, _B_KM = 1e-4, 1e-3, 1.75e-3


def two_area(*, machine: str = "genrou", exciter: str | None = None,
             load_model: str = "kundur", saturation: tuple[float, float] | None = None,
             governor: str | None = None) -> System:
    """Kundur's two-area, four-machine system (Kundur 1994, Example 12.6).

    Parameters
    ----------
    machine : {"genrou", "one_axis", "classical"}
        The machine model of all four generators: the book's data as GENROU (the default), or
        reduced to the one-axis model (``X'_d``, ``X_d``, ``X_q``, ``T'_d0``) or the classical
        model (``X'_d``).
    exciter : {None, "exst1"}
        None: constant field voltage (the book's case a); ``"exst1"``: the thyristor exciter
        :data:`KUNDUR_EXST1` on every machine (case b).
    load_model : {"kundur", "constant_power", "constant_impedance"}
        ``"kundur"``: active power constant current, reactive power constant impedance (the
        book's choice for the small-signal study).
    saturation : (S(1.0), S(1.2)), optional
        GENROU's quadratic saturation (ANDES's curve; the book's exponential curve is not
        available), on every machine; ``machine="genrou"`` only.
    governor : {None, "tgov1"}
        None: constant torque (the book's small-signal cases); ``"tgov1"``: a TGOV1 with its
        default data (5 % droop) on every machine.

    Returns
    -------
    System
        Buses 1-11 (1-4 the 20 kV generator terminals), area 1 = buses 1, 2, 5, 6, 7 and area 2
        = buses 3, 4, 8, 9, 10, 11; G3 is the slack. Power flow: G1, G2, G4 deliver 700 MW at
        1.03 / 1.01 / 1.01 pu; G3 holds 1.03 pu.

    Raises
    ------
    ValueError
        An option outside its choices, naming it (:class:`~powersys.params.ParameterTypeError`
        for one that is neither a str nor None, or a ``saturation`` that is not a pair);
        ``saturation`` with another machine than GENROU, or outside GENROU's range.
    """
    mixes = {"kundur": ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)),
             "constant_power": ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
             "constant_impedance": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0))}
    _option(load_model, "load_model", tuple(mixes))
    _option(exciter, "exciter", (None, "exst1"))
    _option(machine, "machine", ("genrou", "one_axis", "classical"))
    _option(governor, "governor", (None, "tgov1"))
    p_mix, q_mix = mixes[load_model]
    areas = {1: 1, 2: 1, 5: 1, 6: 1, 7: 1, 3: 2, 4: 2, 8: 2, 9: 2, 10: 2, 11: 2}
    buses = tuple(Bus(str(i), base_kv=20.0 if i <= 4 else 230.0, area=areas[i])
                  for i in range(1, 12))

    def line(name, a, b, km):
        return Line(name, str(a), str(b), r=_R_KM * km, x=_X_KM * km, b=_B_KM * km)

    lines = (line("L5-6", 5, 6, 25), line("L6-7", 6, 7, 10),
             line("L7-8a", 7, 8, 110), line("L7-8b", 7, 8, 110),
             line("L8-9a", 8, 9, 110), line("L8-9b", 8, 9, 110),
             line("L9-10", 9, 10, 10), line("L10-11", 10, 11, 25))
    x_t = 0.15 * 100.0 / 900.0
    transformers = tuple(Transformer(f"T{g}", str(g), str(h), r=0.0, x=x_t)
                         for g, h in ((1, 5), (2, 6), (3, 11), (4, 10)))
    loads = (Load("L7", "7", P=9.67, Q=1.0, p_mix=p_mix, q_mix=q_mix),
             Load("L9", "9", P=17.67, Q=1.0, p_mix=p_mix, q_mix=q_mix))
    shunts = (Shunt("C7", "7", b=2.0), Shunt("C9", "9", b=3.5))
    if saturation is not None and machine != "genrou":
        raise ValueError("saturation applies to machine='genrou' only")
    if saturation is not None and (isinstance(saturation, (str, bytes))
                                   or not isinstance(saturation, Sequence)):
        raise ParameterTypeError(f"saturation must be None or (S(1.0), S(1.2)), got "
                                 f"{saturation!r}")
    base = _machine(replace(KUNDUR_GENROU, saturation=saturation), machine)
    exc = KUNDUR_EXST1 if exciter == "exst1" else None
    gov = TGOV1() if governor == "tgov1" else None
    spec = {1: (6.5, 7.0, 1.03, "PV"), 2: (6.5, 7.0, 1.01, "PV"),
            3: (6.175, 0.0, 1.03, "slack"), 4: (6.175, 7.0, 1.01, "PV")}
    generators = tuple(
        Generator(f"G{i}", str(i), machine=replace(base, H=H), exciter=exc, S_rated_mva=900.0,
                  P=P, V=V, control=control, governor=gov)
        for i, (H, P, V, control) in spec.items())
    return System("kundur_two_area", buses, lines, transformers, shunts, loads, generators,
                  base_mva=100.0, f0=60.0)


def _option(value: object, name: str, choices: tuple[str | None, ...]) -> None:
    """``ValueError`` (``ParameterTypeError`` for a value neither a str nor None) naming
    ``name`` unless ``value`` is one of ``choices``."""
    if value is None or isinstance(value, str):
        if value in choices:
            return
        error: type[ValueError] = ValueError
    else:
        error = ParameterTypeError
    listed = " or ".join("None" if c is None else repr(c) for c in choices)
    raise error(f"{name} must be {listed}, got {value!r}")


def _machine(genrou: GENROU, model: str):
    """The book's GENROU data as the model asked for (the same reactances where they exist)."""
    if model == "genrou":
        return genrou
    if model == "one_axis":
        return OneAxisMachine(H=genrou.H, D=genrou.D, Xd=genrou.Xd, Xq=genrou.Xq,
                              Xd_p=genrou.Xd_p, Td0_p=genrou.Td0_p, Ra=genrou.Ra)
    return ClassicalMachine(H=genrou.H, D=genrou.D, Xd_p=genrou.Xd_p, Ra=genrou.Ra)


def ieee9(*, machine: str = "classical") -> System:
    """The WSCC 3-machine, 9-bus system (Anderson & Fouad 2003, Fig. 2.18, Table 2.1).

    Parameters
    ----------
    machine : {"classical", "one_axis"}
        Anderson & Fouad's classical model (``X'_d``, ``H``; their Example 2.6) or the one-axis
        model from the same table (``X_d``, ``X_q``, ``X'_d``, ``T'_d0``). Machine data are on
        the 100 MVA system base, as the book gives them.

    Returns
    -------
    System
        G1 at bus 1 is the slack at 1.04 pu; G2 delivers 163 MW at 1.025 pu, G3 85 MW at
        1.025 pu; loads 125 + j50 (bus 5), 90 + j30 (bus 6), 100 + j35 MVA (bus 8), constant
        power in the power flow and constant impedance in the dynamics.

    Raises
    ------
    ValueError
        ``machine`` outside its choices (:class:`~powersys.params.ParameterTypeError` for one
        that is not a str).
    """
    _option(machine, "machine", ("classical", "one_axis"))
    kv = {1: 16.5, 2: 18.0, 3: 13.8}
    buses = tuple(Bus(str(i), base_kv=kv.get(i, 230.0)) for i in range(1, 10))
    lines = (Line("L4-5", "4", "5", r=0.010, x=0.085, b=0.176),
             Line("L4-6", "4", "6", r=0.017, x=0.092, b=0.158),
             Line("L5-7", "5", "7", r=0.032, x=0.161, b=0.306),
             Line("L6-9", "6", "9", r=0.039, x=0.170, b=0.358),
             Line("L7-8", "7", "8", r=0.0085, x=0.072, b=0.149),
             Line("L8-9", "8", "9", r=0.0119, x=0.1008, b=0.209))
    transformers = (Transformer("T1", "1", "4", x=0.0576), Transformer("T2", "2", "7", x=0.0625),
                    Transformer("T3", "3", "9", x=0.0586))
    z = (1.0, 0.0, 0.0)
    loads = (Load("L5", "5", P=1.25, Q=0.5, p_mix=z, q_mix=z),
             Load("L6", "6", P=0.90, Q=0.30, p_mix=z, q_mix=z),
             Load("L8", "8", P=1.00, Q=0.35, p_mix=z, q_mix=z))
    data = {  # H [s], Xd, Xq, X'd, T'd0 [s] on 100 MVA (Table 2.1)
        1: (23.64, 0.1460, 0.0969, 0.0608, 8.96),
        2: (6.40, 0.8958, 0.8645, 0.1198, 6.00),
        3: (3.01, 1.3125, 1.2578, 0.1813, 5.89)}
    spec = {1: (0.0, 1.04, "slack"), 2: (1.63, 1.025, "PV"), 3: (0.85, 1.025, "PV")}
    gens = []
    for i, (H, Xd, Xq, Xd_p, Td0_p) in data.items():
        if machine == "classical":
            m = ClassicalMachine(H=H, Xd_p=Xd_p)
        else:  # "one_axis"
            m = OneAxisMachine(H=H, Xd=Xd, Xq=Xq, Xd_p=Xd_p, Td0_p=Td0_p)
        P, V, control = spec[i]
        gens.append(Generator(f"G{i}", str(i), machine=m, S_rated_mva=100.0, P=P, V=V,
                              control=control))
    return System("wscc_9bus", buses, lines, transformers, (), loads, tuple(gens),
                  base_mva=100.0, f0=60.0)


def study_smib(case: StudyCase | None = None, *, P: float = 0.9, Vt: float = 1.0,
               wind_speed: float = 12.0, double_circuit: bool = False,
               tcsc_section: float = 0.7) -> System:
    """The study's single machine against an infinite bus as a :class:`System`.

    Buses ``t`` (the terminal), ``m`` (the high-voltage bus) and ``B`` (the infinite bus, at
    ``Network.Vb``); the step-up transformer ``XT`` from t to m, the line ``XL`` from m to B
    with the case's TCSC in series (device ``"TCSC"``, steady compensation ``X0``); the
    one-axis machine with ``Ra = 0`` and the static exciter of the case, delivering ``P`` at
    ``Vt``; the case's wind farm (``"W1"``, at ``wind_speed``) at bus m. Everything is per unit
    on the machine's base (the system base equals it). The ports are ``"G1.exciter"`` (the
    PSS's) and ``"TCSC"`` (the study's lead-lag's).

    With ``double_circuit`` the line is split at a bus ``n`` so that one of its circuits can be
    tripped (the N-1 contingency of the study's held-out test family): the section ``"L"``
    from m to n carries the TCSC and ``tcsc_section`` of the reactance (``tcsc_section · XL``),
    and two equal parallel circuits ``"Ln1"`` and ``"Ln2"`` from n to B of ``2 (1 -
    tcsc_section) XL`` each carry the rest. With both circuits in service the network is the
    single line's (the same ``XL``, the same equilibrium and modes); with one tripped the line
    reactance is ``(1 + (1 - tcsc_section)) XL`` (0.65 pu for the study case's 0.5 pu at the
    default 0.7). The TCSC's section must stay inductive at full compensation:
    ``tcsc_section · XL > X_max``.

    Parameters
    ----------
    case : StudyCase, optional
        Default :class:`~powersys.params.StudyCase` (with its type-3 farm); pass
        ``StudyCase().without_wind()`` for the machine alone.
    P, Vt : float
        The generator's power and terminal voltage [pu].
    wind_speed : float
        The farm's wind speed [m/s] (ignored without a farm).
    double_circuit : bool
        Split the line into the TCSC's section and a double circuit (above).
    tcsc_section : float
        With ``double_circuit``, the TCSC section's share of ``XL``, in (0, 1).

    Raises
    ------
    ValueError
        ``case`` not a :class:`~powersys.params.StudyCase`, ``P`` not finite, ``Vt`` not
        positive, ``wind_speed`` outside [0, 40] m/s, ``tcsc_section`` outside (0, 1) or so
        short that the TCSC at ``X_max`` would make its section capacitive, each named
        (:class:`~powersys.params.ParameterTypeError` for a value of the wrong type).
    """
    case = StudyCase() if case is None else case
    if not isinstance(case, StudyCase):
        raise ParameterTypeError(f"case must be a powersys.params.StudyCase or None, got "
                                 f"{type(case).__name__}")
    P = finite_real(P, "P")
    Vt = real_in_range(Vt, "Vt", 0.0, None, low_open=True)
    wind_speed = check_wind_speed(wind_speed)
    g, e, net, t = case.generator, case.exciter, case.network, case.tcsc
    base = 100.0
    buses = (Bus("t", base_kv=24.0), Bus("m", base_kv=400.0), Bus("B", base_kv=400.0))
    transformers = (Transformer("T", "t", "m", x=net.XT),)
    lines: tuple[Line, ...] = (Line("L", "m", "B", x=net.XL),)
    if double_circuit is not False:
        if double_circuit is not True:
            raise ParameterTypeError(f"double_circuit must be a bool, got {double_circuit!r}")
        tcsc_section = real_in_range(tcsc_section, "tcsc_section", 0.0, 1.0, low_open=True,
                                     high_open=True)
        if not tcsc_section * net.XL > t.X_max:
            raise ValueError(f"tcsc_section = {tcsc_section:g} leaves the TCSC's section "
                             f"{tcsc_section * net.XL:g} pu, not above TCSC.X_max = "
                             f"{t.X_max:g} pu: the compensated section would turn capacitive")
        buses += (Bus("n", base_kv=400.0),)
        rest = 2.0 * (1.0 - tcsc_section) * net.XL
        lines = (Line("L", "m", "n", x=tcsc_section * net.XL), Line("Ln1", "n", "B", x=rest),
                 Line("Ln2", "n", "B", x=rest))
    tcsc = TCSCDevice("TCSC", "L", X0=t.X0, Ts=t.Ts, Ks=t.Ks, X_min=t.X_min, X_max=t.X_max)
    shunts = (Shunt("Cm", "m", b=net.B_shunt),) if net.B_shunt else ()
    machine = OneAxisMachine(H=g.H, D=g.D, Xd=g.Xd, Xq=g.Xq, Xd_p=g.Xd_p, Td0_p=g.Td0_p)
    exciter = StaticExciter(KA=e.KA, TA=e.TA, Efd_min=e.Efd_min, Efd_max=e.Efd_max)
    gen = Generator("G1", "t", machine=machine, exciter=exciter, S_rated_mva=base, P=P, V=Vt)
    farms = () if case.wind is None else (FarmSite("W1", "m", case.wind, wind_speed,
                                                   V_low=net.V_low),)
    return System("study_smib", buses, lines, transformers, shunts, (), (gen,),
                  (InfiniteBus("INF", "B", V=net.Vb),), (tcsc,), farms, base_mva=base, f0=g.f0)
