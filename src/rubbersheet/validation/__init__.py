"""The paper's claims as data, and the scorecard of a model against them
(``rubbersheet validate``, ``rubbersheet calibrate``; docs/validation.md).

- :func:`load_claims`: the claims table (claims.toml), each with its rule of agreement.
- :data:`MODELS`, :class:`Model`: the slope model and car parameters scored.
- :func:`validate`: every claim computed with a model: the scorecard.
- :func:`calibrate`: the parameters the paper does not give, fitted to the training claims;
  :func:`calibrated`: a model with them (by default the calibration shipped with the package);
  :func:`choose`: a model by name, calibrated or not, as ``validate`` and ``predict`` take it.
"""

from .calibration import PARAMETERS, Choice, calibrate, calibrated, choose, read_parameters
from .claims import APPROXIMATE, Claim, load_claims
from .models import MODELS, Model, model
from .scorecard import preset_notes, summary_line, validate

__all__ = ["PARAMETERS", "Choice", "calibrate", "calibrated", "choose", "read_parameters", "APPROXIMATE", "Claim", "load_claims", "MODELS",
           "Model", "model", "preset_notes", "summary_line", "validate"]
