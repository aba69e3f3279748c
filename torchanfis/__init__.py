"""torchanfis: adaptive neuro-fuzzy inference systems (Jang 1993) in PyTorch."""

from .consequents import SugenoConsequents
from .describe import plot_membership, rule_strings
from .estimator import ANFISRegressor
from .init import kmeans, subtractive_clustering
from .io import load, save
from .lstsq import RecursiveLeastSquares, solve_least_squares, solve_normal_equations
from .membership import (
    MEMBERSHIP_FUNCTIONS,
    BellMF,
    GaussianMF,
    MembershipFunction,
    SigmoidMF,
    TriangularMF,
)
from .model import ANFIS
from .rules import GridRules, ScatterRules, normalize_log_firing
from .train import BackpropTrainer, History, HybridTrainer, JangStepRule

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "ANFIS",
    "GaussianMF",
    "BellMF",
    "TriangularMF",
    "SigmoidMF",
    "MembershipFunction",
    "MEMBERSHIP_FUNCTIONS",
    "GridRules",
    "ScatterRules",
    "normalize_log_firing",
    "SugenoConsequents",
    "solve_least_squares",
    "solve_normal_equations",
    "RecursiveLeastSquares",
    "History",
    "HybridTrainer",
    "BackpropTrainer",
    "JangStepRule",
    "ANFISRegressor",
    "rule_strings",
    "plot_membership",
    "save",
    "load",
    "kmeans",
    "subtractive_clustering",
]
