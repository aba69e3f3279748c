"""The network solve of powersys.grid against an independent assembly of the whole network:
the reduced equations (the infinite buses' voltages moved to the right-hand side, the passive
buses eliminated once, only the active block assembled per evaluation), eagerly (LAPACK) and as
the compiled step solves them (the active buses and those its run can fault, or every free bus,
and the unrolled block elimination)."""

from dataclasses import replace

import pytest
import torch

import powersys as ps
from powersys.cases import study_smib, two_area
from powersys.grid import GridModel, _block_solve


def _whole(model, op, x, fault=None, X_tcsc=None):
    """The real (2n x 2n) network equations ``J v = b`` (no nonlinear injections) assembled
    from :meth:`GridModel.admittance` and each machine's stator in the common frame
    ``T^T Z^-1 T`` and Norton source ``T^T Z^-1 E``, the infinite buses' rows identities."""
    n = model.n_bus
    Y = model.admittance(op=op, X_tcsc=X_tcsc, fault=fault)
    G, B = Y.real, Y.imag
    J = torch.stack((torch.stack((G, -B), -1), torch.stack((B, G), -1)), -3)  # (..., n,2,n,2)
    J = J.reshape(*J.shape[:-4], 2 * n, 2 * n).expand(*x.shape[:-1], 2 * n, 2 * n).clone()
    b = torch.zeros(*x.shape[:-1], 2 * n, dtype=x.dtype)
    groups, _ = model.unpack(x, op.delta_ref)
    for grp, members, s in zip(model.machines, model.machine_members, groups, strict=False):
        Ra, Xd, Xq = grp.impedance()
        det = Ra * Ra + Xd * Xq
        scale = model.gen_scale[members]
        Zi = torch.stack((torch.stack((Ra, Xq), -1), torch.stack((-Xd, Ra), -1)), -2) / det[
            :, None, None] * scale[:, None, None]  # (m, 2, 2)
        d = s["delta"]
        T = torch.stack((torch.stack((d.sin(), -d.cos()), -1),
                         torch.stack((d.cos(), d.sin()), -1)), -2)  # (..., m, 2, 2)
        Ed, Eq = grp.emf(s, op.efd[..., members])
        E = torch.stack((torch.zeros_like(Eq) if Ed is None else Ed, Eq), -1)
        Yg = T.mT @ Zi @ T
        src = (T.mT @ Zi @ E[..., None])[..., 0]
        for k, g in enumerate(members.tolist()):
            i = int(model.gen_bus[g])
            J[..., 2 * i:2 * i + 2, 2 * i:2 * i + 2] += Yg[..., k, :, :]
            b[..., 2 * i:2 * i + 2] += src[..., k, :]
    for i, vf in zip(model.inf_bus.tolist(), model.inf_V, strict=True):
        J[..., 2 * i:2 * i + 2, :] = 0.0
        J[..., 2 * i, 2 * i] = J[..., 2 * i + 1, 2 * i + 1] = 1.0
        b[..., 2 * i:2 * i + 2] = vf
    return J, b


def _model_solution(model, op, x, fault=None, X_tcsc=None):
    """The model's own solve of the same equations (one step: they are linear)."""
    groups, _ = model.unpack(x, op.delta_ref)
    terms = [model._stator_terms(st, grp, s, op.efd[..., m])
             for st, grp, s, m in zip(model._stators, model.machines, groups,
                                      model.machine_members, strict=False)]
    net = model._linear_network(
        None, fault, op, None, X_tcsc,
        [(st, t.admittance) for st, t in zip(model._stators, terms, strict=True) if st.salient],
        [(st.rows, t.source) for st, t in zip(model._stators, terms, strict=True)])
    return model.solve_network(op.V0, net, iterations=1), net


def _setting(name, dtype=torch.float64):
    """A model, operating point, perturbed state, fault (complex) and TCSC reactance."""
    gen = torch.Generator().manual_seed(7)
    fault = X_tcsc = None
    if name.startswith("smib"):
        case = ps.StudyCase() if name == "smib_farm" else ps.StudyCase().without_wind()
        model = GridModel(study_smib(case), dtype=dtype)
        op = model.operating_point(model.power_flow(
            P_gen=torch.linspace(0.5, 1.0, 5, dtype=dtype)[:, None]))
        X_tcsc = torch.linspace(0.0, 0.2, 5, dtype=dtype)[:, None]
        if name == "smib_faulted":
            fault = torch.zeros(5, model.n_bus, dtype=torch.complex128 if dtype == torch.float64
                                else torch.complex64)
            fault[:, model.system.bus_index("m")] = 1.0 / complex(0.0, 0.05)
    else:
        system = two_area(exciter="exst1")
        if name == "two_area_tcsc":
            system = replace(system, tcscs=(ps.system.TCSCDevice("TCSC", "L7-8a", X0=0.03),))
            X_tcsc = torch.full((4, 1), 0.05, dtype=dtype)
        model = GridModel(system, dtype=dtype)
        scale = torch.linspace(0.95, 1.05, 4, dtype=dtype)[:, None].expand(4, 2)
        op = model.operating_point(model.power_flow(load_scale=scale))
        if name != "two_area":
            fault = torch.zeros(4, model.n_bus, dtype=torch.complex128 if dtype == torch.float64
                                else torch.complex64)
            fault[:, model.system.bus_index("8")] = 1.0 / complex(0.0, 1e-4)
    x = op.x0 + 0.2 * torch.randn(op.x0.shape, dtype=dtype, generator=gen)
    return model, op, x, fault, X_tcsc


SETTINGS = ["smib", "smib_faulted", "two_area", "two_area_faulted", "two_area_tcsc"]


@pytest.mark.parametrize("name", SETTINGS)
def test_reduced_solve_equals_the_solve_of_the_whole_network(name):
    """The reduced equations give the solution of the whole (2n x 2n) system to rounding
    (relative 1e-12): the study SMIB (its infinite bus's voltage on the right-hand side, the
    TCSC's entries at its column there too, the salient stator at perturbed angles), faulted at
    bus m, and the two-area network (its loads' buses active, the others eliminated), with a
    bolted fault at bus 8 and with a TCSC on a tie circuit, batched."""
    model, op, x, fault, X_tcsc = _setting(name)
    J, b = _whole(model, op, x, fault, X_tcsc)
    whole = torch.linalg.solve(J, b[..., None])[..., 0]
    mine, net = _model_solution(model, op, x, fault, X_tcsc)
    assert torch.allclose(mine.flatten(-2), whole, rtol=1e-12,
                          atol=1e-12 * float(whole.abs().max()))
    active = {"smib": {"t", "m"}, "smib_faulted": {"t", "m"}, "two_area": {"7", "9"},
              "two_area_faulted": {"7", "8", "9"}, "two_area_tcsc": {"7", "8", "9"}}[name]
    names = {model.system.buses[i].name for i in (net.red.part.act[::2] // 2).tolist()}
    assert names == active


@pytest.mark.parametrize("prepared", [True, False])
@pytest.mark.parametrize("name", SETTINGS)
def test_compiled_form_of_the_solve_equals_the_whole_network(name, prepared, monkeypatch):
    """What a compiled step solves (the unrolled 2x2-block elimination without pivoting
    instead of LAPACK, on the active buses and the buses given as faultable by
    ``prepare_compiled_step``, the others eliminated; or, not prepared, every free bus active),
    run eagerly: the solution of the whole system to rounding (relative 1e-10), including a
    bolted fault (the worst-conditioned matrix a simulation meets)."""
    model, op, x, fault, X_tcsc = _setting(name)
    J, b = _whole(model, op, x, fault, X_tcsc)
    whole = torch.linalg.solve(J, b[..., None])[..., 0]
    if prepared:
        faulted = [] if fault is None else [
            model.system.buses[i].name for i in (fault != 0).any(0).nonzero()[:, 0].tolist()]
        model.prepare_compiled_step(None, faulted)
    monkeypatch.setattr(torch.compiler, "is_compiling", lambda: True)
    mine, net = _model_solution(model, op, x, fault, X_tcsc)
    assert torch.allclose(mine.flatten(-2), whole, rtol=1e-10,
                          atol=1e-10 * float(whole.abs().max()))
    names = {model.system.buses[i].name for i in (net.red.part.act[::2] // 2).tolist()}
    if prepared:
        assert net.red is model._compiled_network[1]
        assert names == {"smib": {"t", "m"}, "smib_faulted": {"t", "m"}, "two_area": {"7", "9"},
                         "two_area_faulted": {"7", "8", "9"},
                         "two_area_tcsc": {"7", "8", "9"}}[name]
    else:
        assert net.red.M_T is None and names == set(model.system.bus_names) - {"B"}


def test_block_elimination_equals_lapack():
    """The unrolled block elimination equals LAPACK's solve of a diagonally dominant batch."""
    gen = torch.Generator().manual_seed(1)
    for n in (1, 2, 3):
        A = torch.randn(6, 2 * n, 2 * n, dtype=torch.float64, generator=gen)
        A = A + 4 * torch.eye(2 * n, dtype=torch.float64)
        b = torch.randn(6, 2 * n, dtype=torch.float64, generator=gen)
        blocks = A.unflatten(-1, (n, 2)).unflatten(-3, (n, 2)).transpose(-3, -2)
        mine = _block_solve(blocks, b.unflatten(-1, (n, 2))).flatten(-2)
        assert torch.allclose(mine, torch.linalg.solve(A, b), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("exciter", ["default", None])
def test_float32_solve_agrees_with_the_float64_solve_of_the_same_equations(exciter):
    """In float32 the reduced solve (the two-area system, faulted at bus 8 through 0.01 pu, and
    the study SMIB) agrees with the float64 solve of the whole network assembled from the same
    float32 model, to float32's precision."""
    gen = torch.Generator().manual_seed(2)
    if exciter is None:
        model = GridModel(study_smib(ps.StudyCase().without_wind()), dtype=torch.float32)
        fault = None
    else:
        model = GridModel(two_area(), dtype=torch.float32)
        fault = torch.zeros(model.n_bus, dtype=torch.complex64)
        fault[model.system.bus_index("8")] = 1.0 / complex(0.0, 0.01)
    op = model.operating_point(model.power_flow())
    x = op.x0 + 0.1 * torch.randn(op.x0.shape, dtype=torch.float32, generator=gen)
    J, b = _whole(model, op, x, fault)
    whole = torch.linalg.solve(J.double(), b.double()[..., None])[..., 0]
    mine, _ = _model_solution(model, op, x, fault)
    assert mine.dtype == torch.float32
    assert torch.allclose(mine.flatten(-2).double(), whole, rtol=0,
                          atol=1e-5 * float(whole.abs().max()))


def test_converged_solve_with_injections_has_a_whole_network_residual_at_rounding():
    """The solve to convergence (the loads' constant-current and constant-power shares, the
    farm's injection) leaves the whole network's residual at rounding, passive rows included:
    the two-area system and the study SMIB with its type-3 farm, at perturbed states."""
    for name in ("two_area", "smib_farm"):
        model, op, x, _, _ = _setting(name)
        dx, aux = model.rates(x, op, v_guess=op.V0)
        dx2, aux2 = model.rates(x, op, v_guess=aux["v"], iterations=3)
        assert torch.allclose(aux2["v"], aux["v"], rtol=0, atol=1e-12)
        assert torch.allclose(dx2, dx, rtol=1e-9, atol=1e-9)
