"""Physics layer: membrane, finite-element reference, vehicle mechanics, speed laws.

Pure functions and small immutable parameter objects; SI units; no I/O.
"""
from .membrane import PRESETS as MEMBRANE_PRESETS, Membrane

__all__ = ["Membrane", "MEMBRANE_PRESETS"]
