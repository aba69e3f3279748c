"""torchanfis: adaptive neuro-fuzzy inference systems (Jang 1993) in PyTorch."""

__version__ = "0.1.0"

__all__: list[str] = ["__version__"]
