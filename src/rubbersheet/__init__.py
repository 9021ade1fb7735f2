"""rubbersheet: self-propelled vehicles on highly deformable elastic membranes.

Simulates and analyses the vehicles of Li, Ozkan Aydin, ..., Laguna, Goldman,
"Field-mediated locomotor dynamics on highly deformable surfaces", and maps
their motion to an effective 2+1 spacetime. SI units throughout; radians inside.
"""
__version__ = "0.1.0"

from .physics import Membrane

__all__ = ["Membrane", "__version__"]
