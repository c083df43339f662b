"""The actual robot: a deformed, muscle-driven MuJoCo plant.

See docs/architecture.md, "The simulated robot".

Import :class:`Plant` for commands and sensors. Ground truth lives in :mod:`bodyimage.sim.oracle`
and is for tests and experiment metrics only.
"""

from typing import TYPE_CHECKING

from bodyimage.lazy import lazy_names

if TYPE_CHECKING:  # what static tools (type checkers, the API reference) read
    from bodyimage.loop.interface import MuscleSensors
    from bodyimage.sim.deform import DeformationReport, build_plant_spec
    from bodyimage.sim.plant import Plant

__all__ = ["DeformationReport", "MuscleSensors", "Plant", "build_plant_spec"]
#: Where each name lives. They load on first use, so that ``bodyimage.sim.severity`` can be read
#: without importing MuJoCo (the command line picks its GL backend first).
_HOME = {
    "DeformationReport": "bodyimage.sim.deform",
    "build_plant_spec": "bodyimage.sim.deform",
    "MuscleSensors": "bodyimage.loop.interface",
    "Plant": "bodyimage.sim.plant",
}


__getattr__ = lazy_names(__name__, _HOME)
