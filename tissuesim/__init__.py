"""tissuesim: robotic palpation of viscoelastic soft tissue.

SI units everywhere inside: [m], [s], [N], [N/m], [N s/m], [1/m], [m^2].
"""

from tissuesim.errors import TissueSimError
from tissuesim.protocols import History
from tissuesim.simulate import Response, simulate, simulate_batch

__version__ = "0.1.0"

__all__ = ["History", "Response", "TissueSimError", "__version__", "simulate", "simulate_batch"]
