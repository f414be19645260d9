"""vbi-mc: vehicle-bridge interaction and Monte Carlo serviceability checks for railway bridges.

The public entry points::

    import vbi_mc as vm
    bridge = vm.bridges.song_choi_3span()
    res = vm.simulate(bridge, vm.Passage(vm.trains.ktx(15), 300.0, track=0), model="3d")
    res.deflection("B"), res.torsion("B"), res.to_frame()

The package is grouped by the parts of the workflow (see the README, "Layout"): ``model``
(bridge, trains, track structure), ``excitation`` (irregularity spectra and profiles),
``solve`` (passages, the integrators, responses), ``assess`` (extraction, fatigue, code
checks, reliability), ``campaign`` (files, sampling, execution, the result store) and
``output`` (results from pandas, reports). The module names of the first, flat layout
(``vbi_mc.solver``, ``vbi_mc.limits``, ...) still import: `vbi_mc.aliases` maps each to
its module.
"""

__version__ = "0.1.0"

from vbi_mc import vector_width  # noqa: F401, I001  (before any numba code: it sets the vector width)

# isort: split
from vbi_mc import aliases
from vbi_mc.assess.codes.railway_fatigue import lambda_method
from vbi_mc.assess.extract import Detail
from vbi_mc.excitation import track
from vbi_mc.excitation.track import TrackProfile
from vbi_mc.model import bridges, trains
from vbi_mc.model.bridge import Bridge, Modes, Section
from vbi_mc.model.contact import HertzContact
from vbi_mc.model.track_structure import TrackStructure
from vbi_mc.model.vehicles import Bogie, CarBody, Train, Vehicle
from vbi_mc.solve.response import Response
from vbi_mc.solve.simulate import MODELS, Passage, simulate

aliases.install()

__all__ = [
    "MODELS", "Bogie", "Bridge", "CarBody", "Detail", "HertzContact", "Modes", "Passage",
    "Response", "Section", "TrackProfile", "TrackStructure", "Train", "Vehicle", "__version__",
    "bridges", "lambda_method", "load_campaign", "open_results", "run_campaign", "simulate",
    "track", "trains",
]
# the campaign and results entry points, imported on first use (pydantic, pyarrow, ...)
_LAZY = {"load_campaign": ("vbi_mc.campaign", "load"), "run_campaign": ("vbi_mc.campaign", "run"),
         "open_results": ("vbi_mc.output.results", "open_results")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    # vm.psd, vm.limits, ... : the flat layout's module names, imported on first use
    if name in aliases.FLAT:
        return aliases.load(name)
    raise AttributeError(f"module 'vbi_mc' has no attribute {name!r}")
