"""How many worker processes the experiments' pools start by default. The pools themselves,
and how their workers are set up, are :class:`hmmr_bullet.processes.Pool`'s."""

from __future__ import annotations

from ..processes import default_workers

__all__ = ["default_workers"]
