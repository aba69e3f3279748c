"""powersys: SMIB + TCSC + wind-farm stability toolkit built on torch (and torchanfis).

The public names below cover the plant (parameters, operating point, linearisation,
eigen-analysis, simulation) and the controllers and their tuning; submodules ``ga``, ``metrics``,
``wind``, ``scig`` (the fixed-speed farm), ``kundur``, ``modal``, ``tracking`` (mode tracking,
residues, root loci), ``stability`` (post-disturbance equilibrium, critical clearing time),
``objectives`` (eigenvalue and ITAE objectives), ``costs`` (soft-min damping, LQ cost),
``design`` (phase compensation, gain searches, LQR), ``tuning`` (gradient refinement) and
``training`` (end-to-end training through the simulator) hold the rest. The layers and what each
may import: docs/index.md, "Architecture".

Importing powersys imports neither scipy (the saturated solver of :mod:`powersys.kundur` imports
it when first run) nor matplotlib (the plotting helpers import it when called).
"""

# One version for both distributions: torch-powersys pins torchanfis-hybrid to the same version
# (packaging/powersys/hatch_build.py), which is read from torchanfis/__init__.py.
from torchanfis import __version__ as __version__

from . import (
    cases,
    costs,
    design,
    facts,
    farms,
    ga,
    governors,
    grid,
    kundur,
    loadflow,
    machines,
    metrics,
    modal,
    modeshapes,
    objectives,
    scig,
    signals,
    stability,
    system,
    tracking,
    training,
    transient,
    tuning,
    turbulence,
    wind,
    ybus,
)
from .controllers import CPSS, IEEEST, ANFISController, LeadLag, LinearFeedback, Parallel
from .equilibrium import OperatingPoint, operating_point
from .grid import GridModel, power_flow
from .linear import (
    LinearModel,
    close_loop,
    heffron_phillips,
    heffron_phillips_autograd,
    linearize,
    linearize_system,
)
from .modal import ModalResult, label_modes, modal_analysis, plot_s_plane
from .params import TCSC, Exciter, Generator, Network, SCIGFarm, StudyCase, WindFarm
from .plant import ClosedLoop, Signals
from .simulate import Disturbance, SimulationResult, simulate, standard_disturbances
from .stability import (
    CCTResult,
    PostDisturbanceEquilibrium,
    critical_clearing_time,
    post_disturbance_equilibrium,
)
from .system import System
from .tracking import (
    ModeTrack,
    SwingMode,
    plot_mode_loci,
    plot_root_locus,
    residue_angle,
    residues,
    track_modes,
    track_swing_mode,
)
from .transient import simulate_system

__all__ = [
    "ANFISController", "CCTResult", "CPSS", "ClosedLoop", "Disturbance", "Exciter", "Generator",
    "LeadLag", "LinearFeedback", "LinearModel", "ModalResult", "ModeTrack", "Network",
    "OperatingPoint", "Parallel", "PostDisturbanceEquilibrium", "SCIGFarm", "Signals",
    "SimulationResult", "StudyCase", "SwingMode", "TCSC", "WindFarm", "close_loop", "costs",
    "critical_clearing_time", "design", "ga", "heffron_phillips",
    "heffron_phillips_autograd", "kundur", "label_modes", "linearize", "metrics", "modal",
    "modal_analysis", "objectives", "operating_point", "plot_mode_loci", "plot_root_locus",
    "plot_s_plane", "post_disturbance_equilibrium", "residue_angle", "residues", "scig",
    "simulate", "stability", "standard_disturbances", "track_modes", "track_swing_mode",
    "tracking", "training", "tuning", "turbulence", "wind",
    # the network-general layer (docs/network.md)
    "System", "GridModel", "IEEEST", "cases", "facts", "farms", "governors", "grid",
    "linearize_system", "loadflow", "machines", "modeshapes", "power_flow", "signals",
    "simulate_system", "system", "transient", "ybus",
]
