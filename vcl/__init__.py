"""VCL, the virtual control laboratory.

The framework (this package) knows no particular plant or controller: modules in ``plants/`` and
``controllers/`` (or a third party's) declare themselves with the classes exported here.
"""

from .controller import Action, ActionResult, Controller, ControlStructure, Signals
from .model import Parameter, ParameterError, Variable
from .plant import Plant
from .registry import read_asset, register_controller, register_plant

__all__ = [
    "Action",
    "ActionResult",
    "Controller",
    "ControlStructure",
    "Parameter",
    "ParameterError",
    "Plant",
    "Signals",
    "Variable",
    "read_asset",
    "register_controller",
    "register_plant",
]
__version__ = "0.1.0"
