"""vbi-mc: vehicle-bridge interaction and Monte Carlo serviceability checks for railway bridges.

The public entry points::

    import vbi_mc as vm
    bridge = vm.bridges.song_choi_3span()
    res = vm.simulate(bridge, vm.Passage(vm.trains.ktx(15), 300.0, track=0), model="3d")
    res.deflection("B"), res.torsion("B"), res.to_frame()
"""

from . import vector_width  # noqa: F401  (before any numba code: it sets the vector width)

# isort: split
from . import bridges, trains
from .bridge import Bridge, Modes, Section
from .contact import HertzContact
from .response import Response
from .solver import MODELS, Passage, simulate
from .track import TrackProfile
from .track_structure import TrackStructure
from .vehicles import Bogie, CarBody, Train, Vehicle

__version__ = "0.1.0"

__all__ = [
    "MODELS", "Bogie", "Bridge", "CarBody", "HertzContact", "Modes", "Passage", "Response",
    "Section", "TrackProfile", "TrackStructure", "Train", "Vehicle", "__version__", "bridges",
    "simulate", "trains",
]
