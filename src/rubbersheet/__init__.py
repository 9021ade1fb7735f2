"""rubbersheet: self-propelled vehicles on highly deformable elastic membranes.

Simulates and analyses the vehicles of Li, Ozkan Aydin, ..., Laguna, Goldman,
"Field-mediated locomotor dynamics on highly deformable surfaces", and maps
their motion to an effective 2+1 spacetime. SI units throughout; radians inside.

Layers (docs/architecture.md): :mod:`.physics`, :mod:`.engine`,
:mod:`.spacetime`, :mod:`.analysis`, :mod:`.io`, and the user's side
(:mod:`.experiments`, :mod:`.plot`, :mod:`.sweep`, :mod:`.report`, :mod:`.cli`).
"""
__version__ = "0.2.0"

import importlib
import importlib.util
import sys
import warnings

# The names ``import rubbersheet as rs`` offers, each loaded on first use
# (module-level __getattr__): importing the package stays cheap, and the
# CLI's start-up (``--help``) imports neither numba nor xarray.
_LAZY = {
    "Membrane": ("rubbersheet.physics.membrane", "Membrane"),
    "Vehicle": ("rubbersheet.physics.vehicle", "Vehicle"),
    "Chassis": ("rubbersheet.physics.chassis", "Chassis"),
    "body_pose": ("rubbersheet.physics.chassis", "body_pose"),
    "Run": ("rubbersheet.api", "Run"),
    "TrackAnalysis": ("rubbersheet.api", "TrackAnalysis"),
    "analyze": ("rubbersheet.api", "analyze"),
    "load_scenario": ("rubbersheet.api", "load_scenario"),
    "polar_starts": ("rubbersheet.api", "polar_starts"),
    "simulate": ("rubbersheet.api", "simulate"),
    "run_spec": ("rubbersheet.api", "run_spec"),
    "validate": ("rubbersheet.api", "validate"),
    "predict": ("rubbersheet.api", "predict"),
    "RunOptions": ("rubbersheet.engine.spec", "RunOptions"),
    "RunSpec": ("rubbersheet.engine.spec", "RunSpec"),
    "sweep": ("rubbersheet.sweep", None),  # the subpackage, callable as rubbersheet.api.sweep
    "presets": ("rubbersheet.io.presets", None),
    "compile_engines": ("rubbersheet.api.precompile", "compile_engines"),
}

__all__ = [*_LAZY, "__version__"]


def __getattr__(name):
    """``rubbersheet.<name>`` of :data:`_LAZY`, imported on first use (then
    cached in the module). ``rubbersheet.sweep`` is the subpackage, which is
    callable: ``rs.sweep(...)`` runs :func:`rubbersheet.api.sweep`."""
    if name not in _LAZY:
        raise AttributeError(f"module 'rubbersheet' has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = importlib.import_module(module)
    value = value if attribute is None else getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

# Modules that moved in 0.2, importable under their old names for one release.
MOVED = {
    "rubbersheet.fem": "rubbersheet.physics.fem",
    "rubbersheet.runner": "rubbersheet.experiments.runner",
    # the spacetime's figures moved to the plot layer; a spacetime module may not import it
    "rubbersheet.spacetime.figures": "rubbersheet.plot.spacetime",
}


class _MovedModuleLoader:
    """Fills the old name with the new module's contents (the new module keeps its own spec).
    (A loader and a finder by protocol, without ``importlib.abc``: importing
    that costs a command's start-up 30-50 ms.)"""

    def create_module(self, spec):
        return None  # the default module

    def exec_module(self, module):
        warnings.warn(f"{module.__name__} moved to {MOVED[module.__name__]}; the old name goes in the "
                      "next release", DeprecationWarning, stacklevel=2)
        target = importlib.import_module(MOVED[module.__name__])
        module.__dict__.update({k: v for k, v in vars(target).items() if not k.startswith("__")})


class _MovedModuleFinder:
    def find_spec(self, name, path=None, target=None):
        if name in MOVED:
            return importlib.util.spec_from_loader(name, _MovedModuleLoader())
        return None


if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
    sys.meta_path.append(_MovedModuleFinder())
