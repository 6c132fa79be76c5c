"""The unit of the memory estimate (solver.footprint): a Part is the bytes per particle of one array or group,
as the piece that allocates it declares them (EffectBase.footprint, NeighborGrid.footprint). Kept apart from
footprint so that those pieces import it without importing what footprint imports."""
import math
from typing import NamedTuple

import numpy as np

NEIGHBOUR_MARGIN = 1.25  # neighbours in a squeezed body over those of the rest lattice: the table's width


class Part(NamedTuple):
    """Bytes per particle of one array (or group). kept: declared to the State (its reorder scratch is as
    large as the largest kept array); rolled_back: saved with each step, a second copy."""
    name: str
    bytes: float
    kept: bool = False
    rolled_back: bool = False


def lattice_neighbours(radius):
    """Sites of the cubic lattice (spacing 1) strictly within `radius` of a site, the site included."""
    reach = int(math.ceil(radius))
    k = np.arange(-reach, reach + 1)
    d2 = k[:, None, None] ** 2 + k[None, :, None] ** 2 + k[None, None, :] ** 2
    return int(np.count_nonzero(d2 < radius * radius - 1e-9))
