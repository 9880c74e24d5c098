"""Demonstrations: synthetic ones from noise-free trajectories, your own from CSV/NPY/NPZ
files, and the LASA handwriting data set (optional extra ``[lasa]``)."""

from .files import load_demonstrations
from .synthetic import NOISE_MODELS, Demonstrations, synthesise

__all__ = ["Demonstrations", "NOISE_MODELS", "load_demonstrations", "synthesise"]
