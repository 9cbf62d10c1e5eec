"""Real-time road-friction estimation from intelligent-tire signals."""

from tirefriction._tirefriction import __version__

__all__ = ["__version__"]
