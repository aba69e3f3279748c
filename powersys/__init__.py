"""powersys: SMIB + TCSC + wind-farm stability toolkit built on torch (and torchanfis)."""

__all__: list[str] = []
