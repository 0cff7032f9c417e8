"""Hysteresis models, scikit-learn style (``fit`` / ``partial_fit`` / ``predict``).

- :class:`~smaexp.models.kp.KPModel`: Krasnoselskii-Pokrovskii operators, eqs. (13)-(29).
- :class:`~smaexp.models.glomap.GloMapModel`: GLO-MAP orthogonal-polynomial network,
  eqs. (35)-(42).
- :func:`~smaexp.models.files.save_model` / :func:`~smaexp.models.files.load_model`: model
  files (JSON with provenance).
"""

from smaexp.models.files import load_model, model_from_dict, model_to_dict, save_model
from smaexp.models.glomap import GloMapModel, glomap_basis, glomap_basis_exact, glomap_weight
from smaexp.models.kp import (
    KPMemory,
    KPModel,
    eq28_weights,
    eq29_bounds,
    kp_bounds,
    nonnegative_bounds,
    thesis_ch4_plant,
    thesis_ch4_plant_weights,
    thesis_eq27_input,
)

__all__ = [
    "KPModel", "KPMemory", "GloMapModel", "glomap_basis", "glomap_basis_exact", "glomap_weight",
    "eq28_weights", "eq29_bounds", "nonnegative_bounds", "kp_bounds",
    "thesis_ch4_plant", "thesis_ch4_plant_weights", "thesis_eq27_input",
    "save_model", "load_model", "model_to_dict", "model_from_dict",
]
