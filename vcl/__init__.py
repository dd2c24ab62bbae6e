"""VCL, the virtual control laboratory.

The framework (this package) knows no particular plant or controller: modules in ``plants/`` and
``controllers/`` (or a third party's) declare themselves with the classes exported here.
"""

import sys as _sys
import types as _types
from pathlib import Path as _Path

from .controller import Action, ActionResult, Controller, ControlStructure, DesignDynamics, Signals
from .model import Parameter, ParameterError, Variable
from .plant import Plant
from .registry import read_asset, register_controller, register_plant

__all__ = [
    "Action",
    "ActionResult",
    "Controller",
    "ControlStructure",
    "DesignDynamics",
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


def _modules_of_a_checkout() -> None:
    """Make ``vcl.plants`` and ``vcl.controllers`` importable from a checkout too.

    Installed, the built-in modules are the subpackages ``vcl.plants`` and ``vcl.controllers``;
    in a checkout (and an editable install) they are the folders ``plants/`` and
    ``controllers/`` beside ``vcl/``. Both import under the installed names, so a module that
    is a package (``controllers/pi2/``) and its helpers have one name wherever they run.
    """
    here = _Path(__file__).resolve().parent
    for name in ("plants", "controllers"):
        full = f"{__name__}.{name}"
        folder = here.parent / name
        if full in _sys.modules or (here / name).is_dir() or not folder.is_dir():
            continue
        module = _types.ModuleType(full, f"The built-in {name} (the folder {folder}).")
        module.__path__ = [str(folder)]
        module.__package__ = full
        _sys.modules[full] = module


_modules_of_a_checkout()
