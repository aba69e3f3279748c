"""Run one power-system description through ANDES; write the results as JSON.

This script runs inside the ANDES virtual environment made by ``benchmarks/andes_xcheck.py``
(``benchmarks/.venv-andes`` with ``andes==2.0.0``), never in the project's Python. It imports
nothing from this repository: the system arrives as the plain JSON of
``powersys.system.System.to_dict()`` (network data per unit on ``base_mva``, machine data on
each machine's ``S_rated_mva``), the analyses to run as a small options file.

Usage::

    python _andes_runner.py CASE.json OPTIONS.json OUT.json

``OPTIONS.json``::

    {"pflow": true, "eig": true,
     "tds": null | {"t_end": 10.0, "h": 0.001, "fault_bus": "8", "t_fault": 1.0,
                    "t_clear": 1.1, "trip_line": "L7-8a", "xf": 1e-4, "rf": 0.0,
                    "tol": 1e-6, "fault_scale": 1.0,
                    "record": ["G1.e1q", "G1.vout", "7.v"]}}

``xf``, ``rf``: the fault shunt [pu, system base] (ANDES's default ``xf = 1e-4``, ``rf = 0``);
``tol``: ANDES's Newton tolerance per step (``TDS.config.tol``, ANDES's default 1e-4);
``fault_scale``: ``Fault.config.scale``; ``record``: extra series, ``"<generator>.<var>"``
(a variable of its ANDES machine, else of its exciter) or ``"<bus>.v"`` / ``"<bus>.a"``.

``CASE.json`` may carry one key beyond ``System.to_dict()``, ``"loops"``: damping loops on a
machine's speed deviation ``omega - 1`` [pu], each a washout and two lead-lags
``K sTw/(1 + sTw) (1 + sT1)/(1 + sT2) (1 + sT3)/(1 + sT4)`` with output limits
(powersys's ``LeadLag``/``CPSS``; ``limits`` ``[low, high]``, ``null`` or a ``null`` side for
none)::

    "loops": [{"kind": "cpss", "generator": "G1", "K": 20.0, "Tw": 10.0, "T1": 0.05,
               "T2": 0.02, "T3": 3.0, "T4": 5.4, "limits": null},
              {"kind": "tcsc_leadlag", "tcsc": "TCSC", "generator": "G1", "K": 70.0,
               "Tw": 12.0, "T1": 0.12, "T2": 0.1, "T3": 0.09, "T4": 0.1,
               "limits": [-0.15, 0.15]}]

``cpss`` adds its output to the generator's exciter input; ``tcsc_leadlag`` drives the TCSC
device of that name (its data, ``X0, Ts, Ks, X_min, X_max`` and branch, are the case's
``"tcscs"`` entry). Other keys or kinds exit with status 2.

On success the only line on stdout is the path of ``OUT.json``; ANDES's and this script's
messages go to stderr. A mapping that ANDES cannot represent (a generator under ``PQ``
control, loads with different ZIP mixes, a wind farm) exits with status 2 and a message naming
the element.

Mapping (the choices are repeated under ``"mapping"`` in the output):

* buses, lines, shunts, loads and static generators get the ``Vn`` of their bus and
  ``Sn = base_mva`` where ANDES converts, so that ``r, x, b, g`` reach ANDES unchanged on the
  system base; transformers are ``Line`` with ``trans=1``, ``tap`` and ``phi`` (rad), ``Vn1``
  / ``Vn2`` the two buses' base voltages;
* a generator is ``PV`` or ``Slack`` (power flow) plus ``GENROU`` (``genrou``, ``one_axis``)
  or ``GENCLS`` (``classical``) on its own ``Sn``; ``M = 2 H``; ``one_axis`` is GENROU with
  ``xd2 = xq2 = xd1 = Xd_p``, ``xq1 = xq = Xq``, ``xl = 0`` and zero ``Td20, Tq20, Tq10``,
  which ANDES treats as algebraic equations: then ``psi''_d = e'_q`` and the q axis is the
  synchronous reactance, i.e. the one-axis model exactly (xl then cancels out);
* exciters: ``exst1`` -> ``EXST1``, ``sexs`` -> ``SEXS``, ``static`` -> ``SEXS`` with
  ``TA/TB = 1`` (its lead-lag cancels) and ``TE = TA`` (SEXS's output lag has non-windup
  limits, as the static exciter); no exciter -> constant field voltage (GENROU's own ``vf``).
  ANDES's EXST1 accepts ``TA = 0`` (its regulator lag becomes algebraic), and its output
  limiter tests the rate-feedback signal ``WF_y`` while passing the regulator output
  ``LR_y``: with ``KF = 0`` the ``VR`` limits never act;
* a ``cpss`` loop is ANDES's ``ST2CUT`` (IEEEST cannot hold it exactly: its input filter
  ``F1`` is a ``Lag2ndOrd`` without a bypass, ``dy/dt = x``, ``A2 dx/dt = u - A1 x - y``,
  singular for ``A1 = A2 = 0`` and a lag ``1/(1 + A1 s)`` for ``A1 > 0 = A2``) with
  ``MODE = 1`` (rotor speed deviation ``omega - 1``), ``K1 = K``, ``T1 = 0``
  (transducer lag algebraic: gain ``K`` alone), ``MODE2 = 0``, ``K2 = 0``, ``T2 = 0``
  (input 2 off, no state), washout ``T3 = T4 = Tw`` (ANDES's ``WashoutOrLag`` is
  ``T3 s/(1 + s T4)``), ``T5 = T1``, ``T6 = T2``, ``T7 = T3``, ``T8 = T4`` (the two lead-lags),
  ``T9 = T10 = 0`` (third lead-lag bypassed: ``y = u``, its state algebraic), ``LSMIN``,
  ``LSMAX`` = the limits (``-999``, ``999`` for none) and ``VCU = 999``, ``VCL = -999`` (the
  voltage-dependent output switch never acts). The gain sits in front instead of at the end:
  all blocks before the limiter are linear, so the output ``clip(K l2)`` is the same. Its
  output ``vsout`` enters the exciter's input ``vi`` (``PSSBase``'s ``ExtAlgeb`` adds
  ``ue * vsout`` to the exciter's ``vi`` equation; SEXS's ``vi = vref - v + vsout``), as
  powersys's ``V_ref - V_t + u``. ST2CUT also finds or adds a ``BusFreq`` device on the
  machine's bus; its two states feed nothing with ``MODE = 1`` (decoupled, eigenvalues
  ``-1/Tf``, ``-1/Tw``);
* a ``tcsc_leadlag`` loop is the user model ``XcheckTCSC`` (:func:`_tcsc_model_class`,
  registered at run time by :func:`register_user_models`; ANDES has no TCSC): the same
  washout and lead-lags in ANDES's ``Washout``, ``LeadLag`` and ``GainLimiter`` blocks, the
  firing lag ``Ts dX/dt = X0 + Ks u - X`` as a ``LagAntiWindup`` (non-windup limits
  ``[X_min, X_max]``, as powersys's), and the injections at the branch's two buses of the
  series admittance ``1/(r + j(x - X)) - 1/(r + j(x - X0))``; the branch stays the ``Line``
  with ``x - X0``, so the pair is the branch with ``x - X`` exactly (a TCSC without a loop is
  the fixed ``x - X0`` alone);
* an infinite bus is a ``Slack`` without a machine (it holds ``V`` and the angle in the
  dynamics as well);
* loads are ``PQ`` with the model-wide conversion ``p2z, p2i, p2p`` / ``q2z, q2i, q2q`` set
  from the (common) ``p_mix`` / ``q_mix``, referenced to the power-flow voltage, and
  ``pq2z = 0``: the power flow keeps every load at constant power, as powersys's does
  (ANDES would otherwise turn a load into an impedance outside ``[vmin, vmax]``). ANDES's PQ
  has no low-voltage switch in the dynamics, so ``V_low`` is not represented;
* the fault is ANDES's ``Fault`` (shunt ``rf + j xf`` on the system base) from ``t_fault`` to
  ``t_clear``, and ``trip_line`` opens at ``t_clear`` through a ``Toggle``.

Known limitation (ANDES 2.0.0): with the ``one_axis`` mapping (transient q reactance
``xq1 = xq``, here 1.76 against ``xd1`` 0.3) the first Newton solve after the clearing of a
bolted fault failed in every SMIB probe: it converged to the zero-voltage solution after 70
and 100 ms faults whatever ``Fault.config.scale`` (0.9-1.5), restore mode, line search or
positive ``Td20, Tq20, Tq10``, and did not converge at all after a 10 ms one; the same network
with GENROU data or GENCLS cleared normally, and so did the one-axis machine with a fault
reactance of 0.2 pu (not with 0.05 pu). The output flags such a run
(``zero_voltage_solution``).

Eigenvalues: ANDES's ``EIG`` (state matrix with the algebraic variables and the
zero-time-constant states eliminated). ``eigenvalues`` lists all of them; ``decoupled`` lists
the states whose row or column of the state matrix has no off-diagonal entry (a lead-lag with
``TB = TC``, a washout with ``KF = 0``, the ``BusFreq`` that ST2CUT adds): their eigenvalue is
the diagonal entry, and
``eigenvalues_coupled`` is the spectrum of the rest, the one to compare with a model that
has no such states.
"""

from __future__ import annotations

import datetime
import importlib
import importlib.metadata
import json
import logging
import math
import os
import platform
import sys

# Python put this script's folder (benchmarks/) first on sys.path; drop it so that nothing of
# this repository can shadow ANDES's imports.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import numpy as np  # noqa: E402

log = logging.getLogger("andes_runner")

#: Voltage below which a machine-side bus is taken to sit on the zero-voltage solution.
ZERO_VOLTAGE = 0.05
#: How long [s] it must stay there after the clearing (ANDES issues #337, #424).
ZERO_VOLTAGE_HOLD = 0.1
#: Relative size below which an off-diagonal entry of the state matrix counts as zero.
DECOUPLED_RTOL = 1e-12
#: Participation factors listed per mode.
N_PARTICIPANTS = 4


class MappingError(ValueError):
    """A system description that this runner cannot represent in ANDES."""


# ----------------------------------------------------------------------------- mapping
def _machine_idx(gen: dict) -> str:
    return gen["name"]


def _static_idx(gen: dict) -> str:
    return f"{gen['name']}:pf"


def _exciter_idx(gen: dict) -> str:
    return f"{gen['name']}:exc"


def _common_mix(loads: list[dict], key: str) -> tuple[float, float, float]:
    """The ``(z, i, p)`` mix shared by all loads (ANDES's PQ conversion is model-wide)."""
    mixes = {tuple(float(v) for v in load.get(key, (0.0, 0.0, 1.0))) for load in loads}
    if len(mixes) > 1:
        raise MappingError(f"loads have different {key} values {sorted(mixes)}; ANDES's PQ "
                           "conversion (p2z/p2i/p2p, q2z/q2i/q2q) is one setting for all loads")
    return mixes.pop() if mixes else (0.0, 0.0, 1.0)


def _genrou_params(machine: dict) -> tuple[dict, list[str]]:
    """GENROU parameters for a ``genrou`` or ``one_axis`` machine, and notes on the mapping."""
    notes: list[str] = []
    sat = machine.get("saturation")
    s10, s12 = (0.0, 1.0) if sat is None else (float(sat[0]), float(sat[1]))
    if machine["model"] == "genrou":
        p = dict(ra=machine["Ra"], xl=machine["Xl"], xd=machine["Xd"], xq=machine["Xq"],
                 xd1=machine["Xd_p"], xq1=machine["Xq_p"], xd2=machine["Xd_pp"],
                 xq2=machine["Xq_pp"], Td10=machine["Td0_p"], Tq10=machine["Tq0_p"],
                 Td20=machine["Td0_pp"], Tq20=machine["Tq0_pp"], S10=s10, S12=s12)
    else:  # one_axis
        xd1 = machine["Xd_p"]
        p = dict(ra=machine.get("Ra", 0.0), xl=0.0, xd=machine["Xd"], xq=machine["Xq"], xd1=xd1,
                 xq1=machine["Xq"], xd2=xd1, xq2=xd1, Td10=machine["Td0_p"], Tq10=0.0,
                 Td20=0.0, Tq20=0.0, S10=0.0, S12=1.0)
        notes.append("one_axis as GENROU with xd2 = xq2 = xd1, xq1 = xq, xl = 0 and "
                     "Td20 = Tq20 = Tq10 = 0 (zero time constants: algebraic in ANDES), the "
                     "exact one-axis limit")
    return p, notes


def _exciter_params(exc: dict) -> tuple[str, dict, list[str]]:
    """The ANDES exciter model, its parameters and notes for an exciter description."""
    model = exc["model"]
    if model == "exst1":
        return "EXST1", dict(TR=exc["TR"], KA=exc["KA"], TA=exc["TA"], TB=exc["TB"],
                             TC=exc["TC"], VIMIN=exc["VI_min"], VIMAX=exc["VI_max"],
                             VRMIN=exc["VR_min"], VRMAX=exc["VR_max"], KC=exc["KC"],
                             KF=exc["KF"], TF=exc["TF"]), []
    if model == "sexs":
        return "SEXS", dict(TATB=exc["TA_TB"], TB=exc["TB"], K=exc["K"], TE=exc["TE"],
                            EMIN=exc["E_min"], EMAX=exc["E_max"]), []
    if model == "static":
        return "SEXS", dict(TATB=1.0, TB=1.0, K=exc["KA"], TE=exc["TA"], EMIN=exc["Efd_min"],
                            EMAX=exc["Efd_max"]), [
            "static exciter as SEXS with TA/TB = 1, TB = 1 (lead-lag cancels), K = KA, TE = TA"]
    raise MappingError(f"exciter model {model!r} has no ANDES mapping here")


#: Name of the ANDES user model of a TCSC with its lead-lag (registered by
#: :func:`register_user_models`; distinctive, so that it never meets an ANDES model).
TCSC_MODEL = "XcheckTCSC"
#: The module under ``andes.models`` that holds the user models (it exists only in memory).
USER_MODULE = "xcheck_user"
#: Limits standing for "none" in ANDES's limiter blocks (they need numbers).
NO_LIMIT = 999.0
LOOP_KEYS = {
    "cpss": {"kind", "generator", "K", "Tw", "T1", "T2", "T3", "T4", "limits"},
    "tcsc_leadlag": {"kind", "tcsc", "generator", "K", "Tw", "T1", "T2", "T3", "T4", "limits"},
}


def _tcsc_model_class():
    """The ANDES model class ``XcheckTCSC``: a lead-lag on a machine's speed driving a TCSC.

    Data: ``bus1``, ``bus2`` (the branch's ends), ``syn`` (the machine measured), ``rs``,
    ``xs`` (the branch's series resistance and reactance without the TCSC, system base),
    ``X0, Ts, Ks, Xmin, Xmax`` (the TCSC device) and ``K, Tw, T1, T2, T3, T4, LMIN, LMAX``
    (the lead-lag). Equations::

        sig = omega - 1
        WO: Washout(sig, T = Tw, K = Tw)             sTw/(1 + sTw)
        LL1: LeadLag(WO_y, T1, T2), LL2: LeadLag(LL1_y, T3, T4)
        VSS: GainLimiter(LL2_y, K, R = 1, [LMIN, LMAX])   y = clip(K l2)
        Xin = X0 + Ks VSS_y
        XC: LagAntiWindup(Xin, T = Ts, K = 1, [Xmin, Xmax])   Ts dX/dt = Xin - X, non-windup
        dg + j db = 1/(rs + j (xs - X)) - 1/(rs + j (xs - X0))

    and it injects at ``bus1``, ``bus2`` the flows of a series admittance ``dg + j db``
    between them, written as ANDES's ``Line`` writes its own (``a1.e_str`` etc. with
    ``tap = 1``, ``phi = 0``, no shunt). The branch itself stays an ANDES ``Line`` with
    ``x - X0``: together they are the branch with ``x - X`` exactly, and at ``X = X0`` the
    injection is zero (the model runs in the dynamics only; the power flow sees ``x - X0``).
    """
    from andes.core import (
        Algeb,
        ConstService,
        ExtAlgeb,
        ExtState,
        IdxParam,
        Model,
        ModelData,
        NumParam,
    )
    from andes.core.block import GainLimiter, LagAntiWindup, LeadLag, Washout

    class XcheckTCSCData(ModelData):
        def __init__(self):
            super().__init__()
            self.bus1 = IdxParam(model="Bus", mandatory=True, info="branch from-bus")
            self.bus2 = IdxParam(model="Bus", mandatory=True, info="branch to-bus")
            self.syn = IdxParam(model="SynGen", mandatory=True, info="machine measured")
            self.rs = NumParam(default=0.0, info="branch series resistance (system base)")
            self.xs = NumParam(mandatory=True, info="branch series reactance without TCSC")
            for name, default in (("X0", 0.0), ("Ts", 0.05), ("Ks", 1.0), ("Xmin", 0.0),
                                  ("Xmax", 0.1), ("K", 1.0), ("Tw", 12.0), ("T1", 0.5),
                                  ("T2", 0.1), ("T3", 0.5), ("T4", 0.1),
                                  ("LMIN", -NO_LIMIT), ("LMAX", NO_LIMIT)):
                setattr(self, name, NumParam(default=default, info=name, tex_name=name))

    class XcheckTCSCModel(Model):
        def __init__(self, system, config):
            super().__init__(system, config)
            self.group = "Undefined"
            self.flags.tds = True
            self.omega = ExtState(model="SynGen", src="omega", indexer=self.syn,
                                  tex_name=r"\omega", info="machine speed", is_input=True)
            self.a1 = ExtAlgeb(model="Bus", src="a", indexer=self.bus1, tex_name="a_1")
            self.v1 = ExtAlgeb(model="Bus", src="v", indexer=self.bus1, tex_name="v_1")
            self.a2 = ExtAlgeb(model="Bus", src="a", indexer=self.bus2, tex_name="a_2")
            self.v2 = ExtAlgeb(model="Bus", src="v", indexer=self.bus2, tex_name="v_2")
            self.sig = Algeb(info="speed deviation", v_str="omega - 1",
                             e_str="omega - 1 - sig")
            self.WO = Washout(u=self.sig, T=self.Tw, K=self.Tw)
            self.LL1 = LeadLag(u=self.WO_y, T1=self.T1, T2=self.T2)
            self.LL2 = LeadLag(u=self.LL1_y, T1=self.T3, T2=self.T4)
            self.VSS = GainLimiter(u=self.LL2_y, K=self.K, R=1, lower=self.LMIN,
                                   upper=self.LMAX)
            self.Xin = Algeb(info="TCSC reactance order", v_str="X0",
                             e_str="X0 + Ks * VSS_y - Xin")
            self.XC = LagAntiWindup(u=self.Xin, T=self.Ts, K=1, lower=self.Xmin,
                                    upper=self.Xmax)
            z0 = "(rs ** 2 + (xs - X0) ** 2)"
            z = "(rs ** 2 + (xs - XC_y) ** 2)"
            self.g0 = ConstService(v_str=f"rs / {z0}")
            self.b0 = ConstService(v_str=f"-(xs - X0) / {z0}")
            self.dg = Algeb(info="series conductance change", v_str="0",
                            e_str=f"rs / {z} - g0 - dg")
            self.db = Algeb(info="series susceptance change", v_str="0",
                            e_str=f"-(xs - XC_y) / {z} - b0 - db")
            # the flows into the series admittance dg + j db, as ANDES's Line writes its own
            c, s = "cos(a1 - a2)", "sin(a1 - a2)"
            self.a1.e_str = f"u * (v1 ** 2 * dg - v1 * v2 * (dg * {c} + db * {s}))"
            self.v1.e_str = f"u * (-v1 ** 2 * db - v1 * v2 * (dg * {s} - db * {c}))"
            self.a2.e_str = f"u * (v2 ** 2 * dg - v1 * v2 * (dg * {c} - db * {s}))"
            self.v2.e_str = f"u * (-v2 ** 2 * db + v1 * v2 * (dg * {s} + db * {c}))"

    class XcheckTCSC(XcheckTCSCData, XcheckTCSCModel):
        """TCSC with a speed lead-lag (benchmarks/_andes_runner.py)."""

        def __init__(self, system, config):
            XcheckTCSCData.__init__(self)
            XcheckTCSCModel.__init__(self, system, config)

    XcheckTCSC.__name__ = XcheckTCSC.__qualname__ = TCSC_MODEL
    return XcheckTCSC


def register_user_models() -> None:
    """Make ``XcheckTCSC`` an ANDES model for every ``andes.System`` created afterwards.

    ANDES 2.0.0 instantiates the models listed in ``andes.models.file_classes`` (pairs of a
    module under ``andes.models`` and class names; the documented way to add a model is to
    edit that list): the class goes into an in-memory module ``andes.models.xcheck_user`` and
    the pair is appended to the list. Its numerical code is generated into ANDES's ``pycode``
    folder like any model's (:func:`_load_code`). Idempotent.
    """
    import types

    import andes.models

    full = f"andes.models.{USER_MODULE}"
    if full in sys.modules:
        return
    module = types.ModuleType(full)
    setattr(module, TCSC_MODEL, _tcsc_model_class())
    sys.modules[full] = module
    setattr(andes.models, USER_MODULE, module)
    andes.models.file_classes.append((USER_MODULE, [TCSC_MODEL]))


def _load_code(ss) -> None:
    """Load ANDES's generated code for ``ss``, generating that of stale models in-process.

    (``andes.System``'s own loading would regenerate a stale model in a process pool; here the
    stale model is usually the user model, generated once, then cached by its md5.)
    """
    ss.undill(autogen_stale=False)
    stale = [name for name, model in ss.models.items()
             if getattr(model.calls, "md5", None) != model.get_md5()]
    if stale:
        log.info("generating ANDES code for %s", ", ".join(stale))
        ss.prepare(quick=True, incremental=True, models=stale, nomp=True)
        # ANDES reloads the modules its ``pycode`` package already holds; a new one must be
        # imported once, or the next System of this process would find it stale again
        pycode = sys.modules.get("pycode")
        for name in stale:
            if pycode is not None and not hasattr(pycode, name):
                try:
                    importlib.import_module(f"pycode.{name}")
                except ImportError:
                    log.debug("pycode.%s not importable; regenerated when needed", name)


def _limits(spec: dict) -> tuple[float, float]:
    lim = spec.get("limits")
    lo, hi = (None, None) if lim is None else lim
    return (-NO_LIMIT if lo is None else float(lo)), (NO_LIMIT if hi is None else float(hi))


def _check_loops(case: dict) -> list[dict]:
    """The case's ``loops`` (checked: kinds, keys, the named generator and TCSC exist)."""
    loops = case.get("loops") or []
    gens = {g["name"]: g for g in case.get("generators", [])}
    tcscs = {t["name"] for t in case.get("tcscs", [])}
    for k, spec in enumerate(loops):
        kind = spec.get("kind")
        if kind not in LOOP_KEYS:
            raise MappingError(f"loops[{k}]: kind {kind!r} has no ANDES mapping here "
                               f"(one of {sorted(LOOP_KEYS)})")
        keys = set(spec)
        if keys != LOOP_KEYS[kind]:
            raise MappingError(f"loops[{k}] ({kind}): keys {sorted(keys)}, expected "
                               f"{sorted(LOOP_KEYS[kind])}")
        gen = gens.get(spec["generator"])
        if gen is None or gen["machine"]["model"] == "classical":
            raise MappingError(f"loops[{k}] ({kind}): generator {spec['generator']!r} is not a "
                               "GENROU machine of the case")
        if kind == "cpss" and gen.get("exciter") is None:
            raise MappingError(f"loops[{k}] (cpss): generator {spec['generator']!r} has no "
                               "exciter")
        if kind == "tcsc_leadlag" and spec["tcsc"] not in tcscs:
            raise MappingError(f"loops[{k}] (tcsc_leadlag): no TCSC device {spec['tcsc']!r}")
    return loops


def _st2cut_params(spec: dict) -> dict:
    """ST2CUT parameters whose transfer function is the CPSS of ``spec`` exactly."""
    lo, hi = _limits(spec)
    return dict(MODE=1, MODE2=0, K1=spec["K"], T1=0.0, K2=0.0, T2=0.0, T3=spec["Tw"],
                T4=spec["Tw"], T5=spec["T1"], T6=spec["T2"], T7=spec["T3"], T8=spec["T4"],
                T9=0.0, T10=0.0, LSMIN=lo, LSMAX=hi, VCU=NO_LIMIT, VCL=-NO_LIMIT)


def _tcsc_params(spec: dict, tcsc: dict, branch: dict, kind: str) -> dict:
    """``XcheckTCSC`` parameters for the lead-lag ``spec`` on the device ``tcsc``."""
    if kind == "transformers" and (float(branch.get("tap", 1.0)) != 1.0
                                   or float(branch.get("shift_deg", 0.0)) != 0.0):
        raise MappingError(f"TCSC {tcsc['name']!r}: branch {branch['name']!r} has an off-nominal "
                           "tap or a phase shift (XcheckTCSC writes a plain series branch)")
    lo, hi = _limits(spec)
    return dict(bus1=branch["from_bus"], bus2=branch["to_bus"], rs=branch.get("r", 0.0),
                xs=branch["x"], X0=tcsc["X0"], Ts=tcsc["Ts"], Ks=tcsc["Ks"],
                Xmin=tcsc["X_min"], Xmax=tcsc["X_max"], K=spec["K"], Tw=spec["Tw"],
                T1=spec["T1"], T2=spec["T2"], T3=spec["T3"], T4=spec["T4"], LMIN=lo, LMAX=hi,
                u=int(bool(branch.get("in_service", True))))


def build_system(case: dict, fault: dict | None = None):
    """The ANDES ``System`` of ``case`` (set up, not solved), and notes on the mapping.

    Parameters
    ----------
    case : dict
        The system description (``System.to_dict()``).
    fault : dict or None
        TDS options with ``fault_bus``, ``t_fault``, ``t_clear``, ``xf``, optional ``rf`` and
        ``trip_line``: adds ANDES's ``Fault`` and ``Toggle``.

    Returns
    -------
    andes.System, dict
        The system and ``{"notes": [...], "pq_config": {...}}``.

    Raises
    ------
    MappingError
        A generator under ``PQ`` control, loads with different mixes, an unknown model.
    """
    import andes

    sb = float(case.get("base_mva", 100.0))
    fn = float(case.get("f0", 60.0))
    notes: list[str] = []

    z, i, p = _common_mix(case.get("loads", []), "p_mix")
    qz, qi, qp = _common_mix(case.get("loads", []), "q_mix")
    pq_config = dict(pq2z=0, p2p=p, p2i=i, p2z=z, q2q=qp, q2i=qi, q2z=qz)
    config_option = [f"PQ.{key}={value!r}" for key, value in pq_config.items()]
    q_limited = any(g.get(k) is not None for g in case.get("generators", [])
                    for k in ("Q_min", "Q_max"))
    if q_limited:
        config_option.append("PV.pv2pq=1")
        notes.append("PV.pv2pq = 1 (some generator has Q limits)")
    if case.get("farms"):
        raise MappingError(f"wind farms {[f['name'] for f in case['farms']]} have no ANDES "
                           "mapping here")
    loops = _check_loops(case)
    if any(spec["kind"] == "tcsc_leadlag" for spec in loops):
        register_user_models()
    # through config_option, as ANDES's command line: a model reads some settings (pq2z,
    # pv2pq: the enable flags of its limiters) only when it is constructed
    ss = andes.System(default_config=True, no_output=True, config_option=config_option,
                      no_undill=True)
    _load_code(ss)

    vn = {b["name"]: float(b["base_kv"]) for b in case["buses"]}
    gen_v = {g["bus"]: (g["V"], g.get("angle_deg", 0.0)) for g in case.get("generators", [])}
    gen_v.update({s["bus"]: (s["V"], s.get("angle_deg", 0.0))
                  for s in case.get("infinite_buses", [])})
    # ANDES has no TCSC: a TCSC device enters as its steady compensation, x - X0, in its
    # branch (its firing lag is then a decoupled mode -1/Ts of powersys's model alone); one
    # driven by a loop gets the user model XcheckTCSC as well, which adds the change X - X0
    compensation = {t["branch"]: float(t["X0"]) for t in case.get("tcscs", [])}
    driven = {spec["tcsc"] for spec in loops if spec["kind"] == "tcsc_leadlag"}
    fixed = sorted(t["branch"] for t in case.get("tcscs", []) if t["name"] not in driven)
    if fixed:
        notes.append(f"TCSC as fixed series compensation x - X0 on {fixed}")
    for b in case["buses"]:
        v0, a0 = gen_v.get(b["name"], (1.0, 0.0))
        ss.add("Bus", dict(idx=b["name"], name=b["name"], Vn=vn[b["name"]], v0=v0,
                           a0=math.radians(a0)))
    for ln in case.get("lines", []):
        ss.add("Line", dict(idx=ln["name"], name=ln["name"], bus1=ln["from_bus"],
                            bus2=ln["to_bus"], Sn=sb, fn=fn, Vn1=vn[ln["from_bus"]],
                            Vn2=vn[ln["to_bus"]], r=ln["r"],
                            x=ln["x"] - compensation.get(ln["name"], 0.0), b=ln.get("b", 0.0),
                            u=int(bool(ln.get("in_service", True)))))
    for tr in case.get("transformers", []):
        ss.add("Line", dict(idx=tr["name"], name=tr["name"], bus1=tr["from_bus"],
                            bus2=tr["to_bus"], Sn=sb, fn=fn, Vn1=vn[tr["from_bus"]],
                            Vn2=vn[tr["to_bus"]], r=tr["r"],
                            x=tr["x"] - compensation.get(tr["name"], 0.0), trans=1,
                            tap=tr.get("tap", 1.0), phi=math.radians(tr.get("shift_deg", 0.0)),
                            u=int(bool(tr.get("in_service", True)))))
    for sh in case.get("shunts", []):
        ss.add("Shunt", dict(idx=sh["name"], name=sh["name"], bus=sh["bus"], Sn=sb, fn=fn,
                             Vn=vn[sh["bus"]], g=sh.get("g", 0.0), b=sh.get("b", 0.0)))
    for ld in case.get("loads", []):
        ss.add("PQ", dict(idx=ld["name"], name=ld["name"], bus=ld["bus"], Vn=vn[ld["bus"]],
                          p0=ld["P"], q0=ld["Q"]))

    for g in case.get("generators", []):
        control = g.get("control", "PV")
        if control not in ("PV", "slack"):
            raise MappingError(f"generator {g['name']!r}: control {control!r} has no ANDES "
                               "mapping here (PV and slack only)")
        static = dict(idx=_static_idx(g), name=_static_idx(g), bus=g["bus"], Vn=vn[g["bus"]],
                      Sn=g["S_rated_mva"], p0=g.get("P", 0.0), v0=g["V"])
        for key, name in (("Q_min", "qmin"), ("Q_max", "qmax")):
            if g.get(key) is not None:
                static[name] = g[key]
        if control == "slack":
            ss.add("Slack", dict(static, a0=math.radians(g.get("angle_deg", 0.0))))
        else:
            ss.add("PV", static)
        m = g["machine"]
        common = dict(idx=_machine_idx(g), name=_machine_idx(g), bus=g["bus"],
                      gen=_static_idx(g), Sn=g["S_rated_mva"], Vn=vn[g["bus"]], fn=fn,
                      M=2.0 * m["H"], D=m.get("D", 0.0))
        if m["model"] == "classical":
            ss.add("GENCLS", dict(common, ra=m.get("Ra", 0.0), xd1=m["Xd_p"]))
        elif m["model"] in ("genrou", "one_axis"):
            params, more = _genrou_params(m)
            notes += [f"{g['name']}: {n}" for n in more]
            ss.add("GENROU", dict(common, **params))
        else:
            raise MappingError(f"generator {g['name']!r}: machine model {m['model']!r} has no "
                               "ANDES mapping here")
        if g.get("exciter") is not None:
            model, params, more = _exciter_params(g["exciter"])
            notes += [f"{g['name']}: {n}" for n in more]
            ss.add(model, dict(params, idx=_exciter_idx(g), name=_exciter_idx(g),
                               syn=_machine_idx(g)))
        gov = g.get("governor")
        if gov is not None:
            if gov.get("model") != "tgov1":
                raise MappingError(f"generator {g['name']!r}: governor {gov.get('model')!r} "
                                   "has no ANDES mapping here")
            # ANDES's TGOV1 on the machine's rating (Tn = Sn), no dead band
            ss.add("TGOV1", dict(idx=f"{g['name']}:gov", name=f"{g['name']}:gov",
                                 syn=_machine_idx(g), Tn=g["S_rated_mva"],
                                 **{k: gov[k] for k in ("R", "VMAX", "VMIN", "T1", "T2", "T3",
                                                        "Dt")}))
    for s in case.get("infinite_buses", []):
        ss.add("Slack", dict(idx=s["name"], name=s["name"], bus=s["bus"], Vn=vn[s["bus"]], Sn=sb,
                             v0=s["V"], a0=math.radians(s.get("angle_deg", 0.0))))
    _add_loops(ss, case, loops, notes)

    if fault is not None:
        ss.add("Fault", dict(idx="F1", name="F1", bus=fault["fault_bus"], tf=fault["t_fault"],
                             tc=fault["t_clear"], xf=fault.get("xf", 1e-4),
                             rf=fault.get("rf", 0.0)))
        if fault.get("trip_line"):
            ss.add("Toggle", dict(idx="T1", name="T1", model="Line", dev=fault["trip_line"],
                                  t=fault["t_clear"]))
    ss.setup()
    return ss, {"notes": notes, "pq_config": pq_config, "config_option": config_option}


def _add_loops(ss, case: dict, loops: list[dict], notes: list[str]) -> None:
    """ANDES's devices for the case's ``loops`` (after the machines and exciters)."""
    gens = {g["name"]: g for g in case.get("generators", [])}
    tcscs = {t["name"]: t for t in case.get("tcscs", [])}
    branches = {b["name"]: (kind, b) for kind in ("lines", "transformers")
                for b in case.get(kind, [])}
    for k, spec in enumerate(loops):
        gen = gens[spec["generator"]]
        if spec["kind"] == "cpss":
            idx = f"{gen['name']}:pss{k}"
            ss.add("ST2CUT", dict(_st2cut_params(spec), idx=idx, name=idx,
                                  avr=_exciter_idx(gen)))
            notes.append(f"loops[{k}]: CPSS on {gen['name']} as ST2CUT (speed deviation, "
                         "K1 = K, T1 = 0, washout T3 = T4 = Tw, lead-lags T5/T6 = T1/T2, "
                         "T7/T8 = T3/T4, third lead-lag T9 = T10 = 0, input 2 off)")
        else:
            tcsc = tcscs[spec["tcsc"]]
            kind, branch = branches[tcsc["branch"]]
            idx = f"{tcsc['name']}:ll{k}"
            ss.add(TCSC_MODEL, dict(_tcsc_params(spec, tcsc, branch, kind), idx=idx, name=idx,
                                    syn=_machine_idx(gen)))
            notes.append(f"loops[{k}]: TCSC {tcsc['name']!r} on {branch['name']!r} driven by a "
                         f"lead-lag of {gen['name']}'s speed as the user model {TCSC_MODEL} "
                         "(the branch keeps x - X0; the model injects the change to x - X)")


def _static_model(ss, gen: dict):
    return ss.Slack if gen.get("control") == "slack" else ss.PV


def _machine_model(ss, gen: dict):
    return ss.GENCLS if gen["machine"]["model"] == "classical" else ss.GENROU


# ----------------------------------------------------------------------------- analyses
def run_pflow(ss, case: dict) -> dict:
    """Solve ANDES's power flow on ``ss``; bus voltages and generator P, Q."""
    sb = float(case.get("base_mva", 100.0))
    ss.PFlow.config.tol = 1e-10
    ss.PFlow.run()
    out = {"converged": bool(ss.PFlow.converged), "iterations": int(ss.PFlow.niter),
           "tol": ss.PFlow.config.tol, "buses": [], "generators": [], "infinite_buses": []}
    names = [b["name"] for b in case["buses"]]
    v = ss.Bus.get(src="v", idx=names, attr="v")
    a = ss.Bus.get(src="a", idx=names, attr="v")
    for name, vi, ai in zip(names, v, a, strict=True):
        out["buses"].append({"name": name, "V": float(vi), "angle_deg": math.degrees(ai)})
    rows = [(g["name"], g["bus"], _static_model(ss, g), _static_idx(g))
            for g in case.get("generators", [])]
    for name, bus, model, idx in rows:
        p = float(model.get(src="p", idx=idx, attr="v"))
        q = float(model.get(src="q", idx=idx, attr="v"))
        out["generators"].append({"name": name, "bus": bus, "P_pu": p, "Q_pu": q,
                                  "P_MW": p * sb, "Q_Mvar": q * sb})
    for s in case.get("infinite_buses", []):
        p = float(ss.Slack.get(src="p", idx=s["name"], attr="v"))
        q = float(ss.Slack.get(src="q", idx=s["name"], attr="v"))
        out["infinite_buses"].append({"name": s["name"], "bus": s["bus"], "P_pu": p, "Q_pu": q,
                                      "P_MW": p * sb, "Q_Mvar": q * sb})
    return out


def decoupled_states(A: np.ndarray) -> list[int]:
    """States whose row or column of ``A`` has no off-diagonal entry, peeled off repeatedly.

    Such a state is an eigenvector (column) or a left eigenvector (row) on its own: its
    eigenvalue is the diagonal entry, and the other eigenvalues are those of ``A`` without it.
    """
    keep = list(range(A.shape[0]))
    out: list[int] = []
    tol = DECOUPLED_RTOL * max(float(np.abs(A).max()), 1.0)
    changed = True
    while changed:
        changed = False
        for j in list(keep):
            others = [k for k in keep if k != j]
            if (np.all(np.abs(A[others, j]) <= tol) or np.all(np.abs(A[j, others]) <= tol)):
                keep.remove(j)
                out.append(j)
                changed = True
    return out


def _pairs(values) -> list[list[float]]:
    return [[float(np.real(x)), float(np.imag(x))] for x in values]


def _sorted(values: np.ndarray) -> np.ndarray:
    return values[np.lexsort((values.imag, values.real))]


def _mode_table(A: np.ndarray, names: list[str]) -> list[dict]:
    """Every eigenvalue of ``A`` with frequency, damping ratio and participation factors.

    ``rotor_participation`` is the share of the rotor states (``delta``, ``omega``) in the
    mode's normalised participation factors (|right * left| per state, summing to 1).
    """
    mu, right = np.linalg.eig(A)
    left = np.linalg.inv(right).T
    part = np.abs(right * left)
    part /= part.sum(axis=0, keepdims=True)
    rotor = np.array([n.split(" ", 1)[0] in ("delta", "omega") for n in names])
    order = np.lexsort((mu.imag, mu.real))
    modes = []
    for k in order:
        lam = mu[k]
        mag = abs(lam)
        top = np.argsort(-part[:, k])[:N_PARTICIPANTS]
        modes.append({"eigenvalue": [float(lam.real), float(lam.imag)],
                      "f_hz": float(abs(lam.imag) / (2 * math.pi)),
                      "zeta": float(-lam.real / mag) if mag > 0 else None,
                      "rotor_participation": float(part[rotor, k].sum()),
                      "participation": [[names[j], float(part[j, k])] for j in top]})
    return modes


def run_eig(case: dict) -> dict:
    """ANDES's small-signal analysis of ``case`` at its power-flow operating point."""
    ss, mapping = build_system(case)
    pflow = run_pflow(ss, case)
    if not pflow["converged"]:
        return {"status": "error", "error": "power flow did not converge", "mapping": mapping}
    ss.EIG.run()
    A = np.asarray(ss.EIG.As, dtype=float)
    names = [str(n) for n in ss.EIG.x_name]
    mu = _sorted(np.asarray(ss.EIG.mu, dtype=complex))
    dec = decoupled_states(A)
    rest = [k for k in range(A.shape[0]) if k not in dec]
    coupled = _sorted(np.linalg.eigvals(A[np.ix_(rest, rest)]))
    return {"status": "ok", "n_states": int(A.shape[0]), "n_states_dae": int(ss.dae.n),
            "state_names": names, "eigenvalues": _pairs(mu),
            "decoupled": [{"state": names[j], "eigenvalue": float(A[j, j])} for j in dec],
            "eigenvalues_coupled": _pairs(coupled),
            "modes": _mode_table(A, names), "mapping": mapping}


def _machine_buses(case: dict) -> set[str]:
    """Machine terminal buses and their neighbours over in-service branches."""
    gen_buses = {g["bus"] for g in case.get("generators", [])}
    out = set(gen_buses)
    for br in case.get("lines", []) + case.get("transformers", []):
        if br.get("in_service", True):
            if br["from_bus"] in gen_buses:
                out.add(br["to_bus"])
            if br["to_bus"] in gen_buses:
                out.add(br["from_bus"])
    return out


def zero_voltage_check(t: np.ndarray, v: dict[str, np.ndarray], buses: set[str],
                       t_clear: float) -> dict:
    """Whether, after ``t_clear``, a bus of ``buses`` stays below ``ZERO_VOLTAGE`` pu.

    ANDES's first Newton solve after a fault clearing can converge to the network's
    zero-voltage solution (ANDES issues #337, #424): the voltages then stay near zero with the
    machines' fluxes decaying. Such a run is flagged and must not be compared against.
    """
    after = t > t_clear
    hits = []
    for bus in sorted(buses):
        low = after & (v[bus] < ZERO_VOLTAGE)
        if not low.any():
            continue
        # the longest run of consecutive post-clearing samples below the threshold
        longest, start = 0.0, None
        for k in np.flatnonzero(after):
            if low[k]:
                start = t[k] if start is None else start
                longest = max(longest, t[k] - start)
            else:
                start = None
        if longest >= ZERO_VOLTAGE_HOLD:
            hits.append({"bus": bus, "seconds_below": float(longest),
                         "V_min": float(v[bus][after].min())})
    return {"zero_voltage_solution": bool(hits), "buses": hits, "threshold_pu": ZERO_VOLTAGE,
            "hold_s": ZERO_VOLTAGE_HOLD}


def _record(ss, case: dict, name: str, ts) -> np.ndarray:
    """The series of ``"<generator>.<variable>"`` (machine, then exciter) or ``"<bus>.v|a"``."""
    dev, _, var = name.rpartition(".")
    gens = {g["name"]: g for g in case.get("generators", [])}
    candidates = []
    if dev in gens:
        g = gens[dev]
        candidates.append((_machine_model(ss, g), _machine_idx(g)))
        if g.get("exciter") is not None:
            exc = _exciter_params(g["exciter"])[0]
            candidates.append((getattr(ss, exc), _exciter_idx(g)))
    elif dev in {b["name"] for b in case["buses"]}:
        candidates.append((ss.Bus, dev))
    for model, idx in candidates:
        item = getattr(model, var, None)
        if item is not None and hasattr(item, "a") and hasattr(item, "v_code"):
            addr = int(model.get(src=var, idx=idx, attr="a"))
            return ts.x[:, addr] if item.v_code == "x" else ts.y[:, addr]
    raise MappingError(f"record {name!r}: no variable {var!r} on {dev!r}")


def run_tds(case: dict, opts: dict) -> dict:
    """ANDES's time-domain simulation of ``case`` with the fault and trip of ``opts``."""
    ss, mapping = build_system(case, fault=opts)
    pflow = run_pflow(ss, case)
    if not pflow["converged"]:
        return {"status": "error", "error": "power flow did not converge", "mapping": mapping}
    cfg = ss.TDS.config
    cfg.tf = float(opts["t_end"])
    cfg.tstep = float(opts["h"])
    cfg.fixt = 1
    cfg.shrinkt = 1
    cfg.tol = float(opts.get("tol", 1e-6))
    cfg.no_tqdm = 1
    # initial guess of the algebraic variables after the clearing = pre-fault values * scale
    # (the maintainers' workaround for a clearing that does not converge, ANDES issue #424)
    ss.Fault.config.scale = float(opts.get("fault_scale", 1.0))
    ss.TDS.run()
    ts = ss.dae.ts
    ts.unpack()
    t = np.asarray(ts.t, dtype=float)
    steps = np.diff(t)
    gens = {}
    for g in case.get("generators", []):
        model, idx = _machine_model(ss, g), _machine_idx(g)
        a_delta = int(model.get(src="delta", idx=idx, attr="a"))
        a_omega = int(model.get(src="omega", idx=idx, attr="a"))
        gens[g["name"]] = {"delta_deg": np.degrees(ts.x[:, a_delta]).tolist(),
                           "omega": ts.x[:, a_omega].tolist()}
    bus_v = {}
    for b in case["buses"]:
        bus_v[b["name"]] = ts.y[:, int(ss.Bus.get(src="v", idx=b["name"], attr="a"))]
    check = zero_voltage_check(t, bus_v, _machine_buses(case), float(opts["t_clear"]))
    recorded = {name: _record(ss, case, name, ts).tolist() for name in opts.get("record", [])}
    h = float(opts["h"])
    # ANDES brackets every event time te with steps to te - 1e-4 and te + 1e-4
    # (System.store_switch_times), and shrinks a step that does not converge (shrinkt = 1)
    irregular = np.flatnonzero(np.abs(steps - h) > 1e-9 * h)
    return {"status": "ok", "t": t.tolist(), "generators": gens,
            "bus_v": {k: v.tolist() for k, v in bus_v.items()}, "recorded": recorded,
            "t_end_reached": bool(t[-1] >= cfg.tf - 1e-9), "busted": bool(ss.TDS.busted),
            "steps": {"n": int(steps.size), "h_set": h, "h_min": float(steps.min()),
                      "h_max": float(steps.max()),
                      "not_h": [[float(t[k]), float(steps[k])] for k in irregular]},
            "config": {"method": cfg.method, "fixt": cfg.fixt, "shrinkt": cfg.shrinkt,
                       "tstep": cfg.tstep, "tol": cfg.tol, "criteria": cfg.criteria,
                       "fault_xf": opts.get("xf", 1e-4), "fault_rf": opts.get("rf", 0.0),
                       "fault_restore": ss.Fault.config.restore,
                       "fault_mode": ss.Fault.config.mode,
                       "fault_scale": ss.Fault.config.scale},
            **check, "pflow": pflow, "mapping": mapping}


# ----------------------------------------------------------------------------- main
def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def run(case: dict, options: dict) -> dict:
    """All analyses of ``options`` on ``case``; the result document."""
    out = {"andes_version": _version("andes"), "numpy_version": np.__version__,
           "python": platform.python_version(),
           "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "case": case.get("name")}
    if options.get("pflow", True):
        ss, mapping = build_system(case)
        out["pflow"] = run_pflow(ss, case)
        out["mapping"] = mapping
    if options.get("eig"):
        out["eig"] = run_eig(case)
    if options.get("tds"):
        out["tds"] = run_tds(case, options["tds"])
    return out


def main(argv: list[str]) -> int:
    """Entry point: ``CASE.json OPTIONS.json OUT.json``."""
    if len(argv) != 3:
        print(__doc__.split("Usage::", 1)[1].split("``OPTIONS", 1)[0].strip(), file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("andes").setLevel(logging.WARNING)
    with open(argv[0], encoding="utf-8") as fh:
        case = json.load(fh)
    with open(argv[1], encoding="utf-8") as fh:
        options = json.load(fh)
    try:
        out = run(case, options)
    except MappingError as exc:
        log.error("%s", exc)
        return 2
    with open(argv[2], "w", encoding="utf-8") as fh:
        json.dump(out, fh)
    print(argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
