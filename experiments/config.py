"""Settings of the reproduction study (one place; ``--quick`` shrinks the expensive ones)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from powersys import SCIGFarm, StudyCase, WindFarm

__all__ = ["StudyConfig", "CONTROLLERS", "MAIN_FARM", "FARM_VARIANTS", "farm_case"]

#: Controller names in the order of the paper's tables (plus the AVR-only baseline).
CONTROLLERS = ("none", "CPSS", "ANFIS-PSS", "GA-LL", "ANFIS-GA-LL-TCSC")

#: The farm of the main tables: the type-3 farm with voltage (droop) control at bus m.
MAIN_FARM = "type-3, V control"
#: The farm types of the extra rows (controllers designed on the main farm, evaluated on these).
FARM_VARIANTS = ("type-3, unity pf", "SCIG")


def farm_case(name: str) -> StudyCase:
    """The study case with the farm ``name`` (:data:`MAIN_FARM` or one of :data:`FARM_VARIANTS`)."""
    farms = {MAIN_FARM: WindFarm(), "type-3, unity pf": WindFarm(q_control="unity"),
             "SCIG": SCIGFarm()}
    if name not in farms:
        raise ValueError(f"unknown farm {name!r}; expected one of {sorted(farms)}")
    return StudyCase(wind=farms[name])


@dataclass(frozen=True)
class StudyConfig:
    """Everything that fixes the numbers in ``results/``.

    The plant is ``powersys.StudyCase()`` (``docs/model.md``, the study case); the wind speeds
    stand for the paper's three regimes (sub-synchronous, synchronous, super-synchronous).
    """

    P: float = 0.9  #: generator loading [pu]
    Vt: float = 1.0  #: terminal voltage [pu]
    wind_speeds: tuple[float, ...] = (8.0, 12.0, 18.0)  #: one per regime [m/s]
    seed: int = 0
    # evaluation (Table 4, figures 8-9)
    t_end: float = 10.0  #: horizon of the evaluation runs [s]
    dt: float = 0.005  #: RK4 step of the evaluation runs [s]
    cct_upper: float = 1.0  #: longest fault tried by the critical-clearing-time search [s]
    cct_tol: float = 1e-3  #: bracket width of the critical clearing time [s]
    #: horizon after clearing that decides loss of synchronism [s] (10 s: the PSS rows lose
    #: synchronism after several swings, up to 6 s after clearing; a 3-s window overstated
    #: their CCTs by up to 4 ms)
    cct_t_after: float = 10.0
    #: the CCT is searched again over ``cct_t_after + cct_t_check`` from the same runs and
    #: reported beside it (``horizon_converged`` where the two agree within ``cct_tol``) [s]
    cct_t_check: float = 5.0
    # tuning
    damping_kappa: float = 100.0  #: sharpness of the soft-min damping (powersys.costs)
    cpss_zeta: float = 0.2  #: damping target of phase_compensation_cpss (its lead times only)
    cpss_gain_max: float = 100.0  #: largest gain tried for the Kundur CPSS
    cpss_gain_grid: int = 400  #: gains tried on (0, cpss_gain_max] before golden section
    ga_pop: int = 54  #: paper Table 1
    ga_generations: int = 50  #: paper Table 1
    refine_steps: int = 10  #: L-BFGS iterations (up to 20 evaluations each) after each GA
    refine_study_seeds: int = 5  #: seeds of the GA-vs-GA+refinement comparison
    refine_study_generations: int = 35  #: generations of the shorter GA before refinement
    refine_study_eval_cost: float = 15.0  #: a lone evaluation, in batched-GA evaluations
    refine_study_grad_cost: float = 40.0  #: a value with its gradient, in the same units
    rate_time_constant: float | None = 0.02  #: ANFIS rate-input filter [s]; None: exact dω/dt
    lqr_q_omega: float = 1e4  #: speed weight of the LQR teacher of the parallel ANFIS (R = 1)
    train_t_end: float = 5.0  #: horizon of the ITAE objective of the parallel GA [s]
    train_dt: float = 0.01  #: RK4 step of that objective [s]
    parallel_generations: int = 12  #: GA generations of the 9-variable parallel tuning (ITAE)
    anfis_epochs: int = 150  #: hybrid-learning epochs of both ANFIS controllers
    anfis_mfs: int = 5  #: Gaussian membership functions per input of both ANFIS (25 rules)
    anfis_lr: float = 0.01  #: Adam step of the premises in hybrid learning
    anfis_ridge: float = 1e-3  #: ridge of the consequents' least squares (unfired rules stay ~0)
    anfis_max_samples: int = 4000  #: imitation samples kept (every k-th, k = n // this)
    anfis_holdout_every: int = 5  #: one imitation sample in this many validates the training
    # end-to-end training through the simulator (powersys.training)
    e2e_steps: int = 12  #: Adam steps of the ANFIS-PSS
    parallel_e2e_steps: int = 6  #: Adam steps of the parallel controller (about its GA's time)
    e2e_lr: float = 0.02  #: Adam's relative learning rate
    e2e_validate_every: int = 3  #: validation period [steps]
    e2e_t_end: float = 4.0  #: horizon of the training scenarios [s]
    e2e_dt: float = 0.02  #: RK4 step of the training scenarios [s]
    train_P: tuple[float, ...] = (0.5, 0.75, 1.0)  #: training loadings [pu]
    train_wind: tuple[float, ...] = (4.0, 10.0, 16.0, 24.0)  #: training wind speeds [m/s]
    val_P: tuple[float, ...] = (0.6, 0.9)  #: validation loadings (not trained on) [pu]
    val_wind: tuple[float, ...] = (7.0, 13.0, 20.0)  #: validation wind speeds [m/s]
    tcsc_limits: tuple[float, float] = (-0.15, 0.15)  #: u_tcsc limits (X stays in [0, 0.3])
    pss_limits: tuple[float, float] = (-0.1, 0.1)  #: u_pss limits [pu]
    # robustness sweep (beyond the paper)
    sweep_P: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    sweep_wind: tuple[float, ...] = (4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 24.0)
    #: the finer grid the robust design is checked on (not tuned on)
    fine_P: tuple[float, ...] = (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0)
    fine_wind: tuple[float, ...] = tuple(4.0 + 0.5 * i for i in range(41))
    farm_variants: tuple[str, ...] = FARM_VARIANTS  #: extra rows: other farm types
    quick: bool = False

    @classmethod
    def quick_mode(cls) -> StudyConfig:
        """A smoke run (under a minute: 54 s measured on a 2-core CPU): tiny GA and training
        budgets, short horizons."""
        return replace(cls(), t_end=2.5, dt=0.02, ga_pop=16, ga_generations=6, refine_steps=2,
                       refine_study_seeds=2, refine_study_generations=3, train_t_end=2.0,
                       train_dt=0.02, cct_tol=2e-2, cct_t_after=1.0, cct_t_check=0.5, cct_upper=0.5,
                       parallel_generations=2, anfis_epochs=10, e2e_steps=1,
                       parallel_e2e_steps=1, e2e_validate_every=1, e2e_t_end=2.0,
                       train_P=(0.6, 1.0), train_wind=(6.0, 18.0), val_P=(0.8,),
                       val_wind=(12.0,), sweep_P=(0.6, 0.9), sweep_wind=(6.0, 12.0, 18.0),
                       fine_P=(0.7,), fine_wind=(9.0, 15.0), farm_variants=("SCIG",),
                       quick=True)

    def to_dict(self) -> dict:
        return asdict(self)
