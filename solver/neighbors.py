"""Fixed-radius neighbour search on a uniform grid with counting sort.

Cells have the search radius as their edge, so the neighbours of a particle lie
in the 27 cells around its own. Cells map to the slots of a fixed-size table
laid over the particles' box (coordinates wrapped to a power of two per axis,
see _slot): cells next to each other in space are next to each other in
memory, and a body spread wider than the table only makes distant cells share
slots, which costs time, never correctness (a candidate is accepted only from
the cell it really belongs to). The result is a padded neighbour table (N x K,
self included) that every effect of a step reads. K grows (doubling) when a
step finds a particle with more neighbours than it holds, and narrows back to
the first width (doubled as often as needed) once the widest row fills at most
NARROW of that narrower width (particles piled up and spread again).

The query works cell by cell: the particles of the 27 cells around a cell are
copied once into a contiguous per-thread buffer, and every particle of the
cell (about 8 at the default radius) tests that buffer with a branch-free
loop. At 10k particles of the default scene (one run, same state) the whole
build fell from 9.1 ms (a per-particle query over a random hash, which missed
the cache on most of its 27 look-ups) to 4.7 ms, with the same neighbours in
the same order.
"""
import math

import numba
import numpy as np
from numba import njit, prange

from .parts import NEIGHBOUR_MARGIN, Part, lattice_neighbours

CAPACITY = 48  # the neighbour table's first width
NARROW = 0.75  # a widened table narrows to the first width (doubled) whose NARROW share holds the widest row


def table_bits(n):
    """log2 of the hash table's slots: at least 4 per particle."""
    return max(6, int(np.ceil(np.log2(4 * max(n, 1)))))


@njit(cache=True, inline='always')
def _slot(cx, cy, cz, g):
    """The table slot of a cell: its coordinates relative to the grid's corner,
    each wrapped to a power of two, packed z fastest. While the particles' box
    fits the table (nearly always) no two cells share a slot and cells next to
    each other in space sit next to each other in memory, which is what makes
    the 27-cell look-up cheap (a random hash missed the cache on every look-up)."""
    return ((((cx - g[0]) & g[3]) << g[6]) | (((cy - g[1]) & g[4]) << g[7])
            | ((cz - g[2]) & g[5]))


def cell_key(cx, cy, cz):
    """A lattice cell packed into one int64, 21 bits per axis (cells wrap after 2^21); integers or integer
    arrays (the keyframe fill packs its lattice sites the same way)."""
    return ((cx & 0x1FFFFF) << 42) | ((cy & 0x1FFFFF) << 21) | (cz & 0x1FFFFF)


_key = njit(cache=True, inline='always')(cell_key)


@njit(cache=True, parallel=True)
def _assign_cells(x, inv_cell, cells, keys):
    for i in prange(x.shape[0]):
        cx = np.int64(np.floor(x[i, 0] * inv_cell))
        cy = np.int64(np.floor(x[i, 1] * inv_cell))
        cz = np.int64(np.floor(x[i, 2] * inv_cell))
        cells[i, 0] = cx
        cells[i, 1] = cy
        cells[i, 2] = cz
        keys[i] = _key(cx, cy, cz)


@njit(cache=True)
def _bounds(cells, box):
    """box[0] = the smallest cell coordinates, box[1] the largest (serial: a reduction)."""
    box[0, :] = cells[0]
    box[1, :] = cells[0]
    for i in range(1, cells.shape[0]):
        for a in range(3):
            box[0, a] = min(box[0, a], cells[i, a])
            box[1, a] = max(box[1, a], cells[i, a])


@njit(cache=True, inline='always')
def _bits_for(extent):
    b = 0
    while (1 << b) < extent:
        b += 1
    return b


@njit(cache=True)
def _fit_table(box, table_bits, g):
    """Lay the table over the cell box plus one cell each side: a power of two
    per axis, halving the longest axis (it then wraps) while the table has too
    few slots. Writes the geometry g that _slot reads; returns the slots used."""
    bx = _bits_for(box[1, 0] - box[0, 0] + 3)
    by = _bits_for(box[1, 1] - box[0, 1] + 3)
    bz = _bits_for(box[1, 2] - box[0, 2] + 3)
    while bx + by + bz > table_bits:
        if bx >= by and bx >= bz:
            bx -= 1
        elif by >= bz:
            by -= 1
        else:
            bz -= 1
    g[0], g[1], g[2] = box[0, 0] - 1, box[0, 1] - 1, box[0, 2] - 1
    g[3], g[4], g[5] = (1 << bx) - 1, (1 << by) - 1, (1 << bz) - 1
    g[6], g[7] = by + bz, bz
    return 1 << (bx + by + bz)


@njit(cache=True, parallel=True)
def _assign_slots(cells, g, slots):
    for i in prange(cells.shape[0]):
        slots[i] = _slot(cells[i, 0], cells[i, 1], cells[i, 2], g)


@njit(cache=True)
def _counting_sort(slots, keys, n_slots, bucket_start, cursor, order):
    """Particle indices sorted by slot, and within a slot by cell: O(N + slots).

    Stable, so a slot holding one cell (all of them while the box fits the
    table) keeps index order; a slot shared by wrapped cells is insertion-sorted
    by cell key so that every cell is one contiguous run."""
    bucket_start[:n_slots + 1] = 0
    for i in range(slots.shape[0]):
        bucket_start[slots[i] + 1] += 1
    for b in range(1, n_slots + 1):
        bucket_start[b] += bucket_start[b - 1]
    cursor[:n_slots] = bucket_start[:n_slots]
    for i in range(slots.shape[0]):
        h = slots[i]
        order[cursor[h]] = i
        cursor[h] += 1
    for i in range(slots.shape[0]):
        h = slots[i]
        b0, b1 = bucket_start[h], bucket_start[h + 1]
        if order[b0] != i or b1 - b0 < 2:
            continue  # each slot once, from its first particle
        for k in range(b0 + 1, b1):
            item = order[k]
            m = k - 1
            while m >= b0 and keys[order[m]] > keys[item]:
                order[m + 1] = order[m]
                m -= 1
            order[m + 1] = item


@njit(cache=True)
def _find_runs(x, order, keys, xs, sorted_keys, run_start):
    """Gather positions and keys in sorted order; mark where each cell's run starts.
    Returns the number of runs (occupied cells) and the longest."""
    runs = 0
    for k in range(order.shape[0]):
        i = order[k]
        xs[k, 0] = x[i, 0]
        xs[k, 1] = x[i, 1]
        xs[k, 2] = x[i, 2]
        sorted_keys[k] = keys[i]
        if k == 0 or keys[i] != sorted_keys[k - 1]:
            run_start[runs] = k
            runs += 1
    run_start[runs] = order.shape[0]
    longest = 0
    for r in range(runs):
        longest = max(longest, run_start[r + 1] - run_start[r])
    return runs, longest


@njit(cache=True, inline='always')
def _cell_range(cx, cy, cz, g, bucket_start, sorted_keys):
    """[k0, k1) of the run of cell (cx, cy, cz) in sorted order (empty if unoccupied)."""
    key = _key(cx, cy, cz)
    h = _slot(cx, cy, cz, g)
    k0, k1 = bucket_start[h], bucket_start[h + 1]
    while k0 < k1 and sorted_keys[k0] != key:
        k0 += 1
    end = k0
    while end < k1 and sorted_keys[end] == key:
        end += 1
    return k0, end


@njit(cache=True, parallel=True)
def _query(radius, runs, run_start, order, cells, g, bucket_start, xs, sorted_keys,
           buf_x, buf_i, buf_d, table, counts):
    """Fill each particle's row of `table`; return the largest count seen.

    One iteration per occupied cell, writing the rows of that cell's particles
    only; buf_x/buf_i/buf_d[thread] is that thread's candidate scratch. For
    each particle the squared distances to all candidates are taken first, in
    a loop of its own (SIMD), then every candidate is written at the row's
    next free column and kept only if it is a neighbour (branch-free): 1.5x
    faster than both in one loop (10k particles, one thread, same state). The
    last column is scratch, never a neighbour: a row holding exactly the
    capacity keeps its last neighbour, and a row that would overflow keeps
    counting but stops growing, so the caller can grow the table and query
    again."""
    last = table.shape[1] - 1
    r2 = radius * radius
    for r in prange(runs):
        t = numba.get_thread_id()
        bx = buf_x[t]
        bi = buf_i[t]
        bd = buf_d[t]
        s0, s1 = run_start[r], run_start[r + 1]
        i0 = order[s0]
        m = 0
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    k0, k1 = _cell_range(cells[i0, 0] + dx, cells[i0, 1] + dy, cells[i0, 2] + dz,
                                         g, bucket_start, sorted_keys)
                    for k in range(k0, k1):
                        bx[0, m] = xs[k, 0]
                        bx[1, m] = xs[k, 1]
                        bx[2, m] = xs[k, 2]
                        bi[m] = order[k]
                        m += 1
        for s in range(s0, s1):
            i = order[s]
            xi0, xi1, xi2 = xs[s, 0], xs[s, 1], xs[s, 2]
            for q in range(m):
                d0 = bx[0, q] - xi0
                d1 = bx[1, q] - xi1
                d2 = bx[2, q] - xi2
                bd[q] = d0 * d0 + d1 * d1 + d2 * d2
            c = 0
            for q in range(m):
                table[i, min(c, last)] = bi[q]
                c += bd[q] < r2
            counts[i] = c
    return counts.max()


class NeighborGrid:
    """Neighbours within `radius` (strictly closer), the particle itself included.

    After `build(x)`: `table[i, :counts[i]]` are the neighbours of particle i,
    and `order` lists the particles sorted by grid cell (used to reorder
    particle arrays for memory locality)."""

    def __init__(self, n, radius, capacity=CAPACITY):
        if radius <= 0.0:
            raise ValueError(f'neighbour radius must be positive, got {radius}')
        self.radius = float(radius)
        self.inv_cell = 1.0 / self.radius
        self.table_bits = table_bits(n)
        self.cells = np.empty((n, 3), dtype=np.int64)
        self.keys = np.empty(n, dtype=np.int64)
        self.box = np.empty((2, 3), dtype=np.int64)
        self.geometry = np.empty(8, dtype=np.int64)  # corner, wrap masks, shifts (see _slot)
        self.n_slots = 0
        self.slots = np.empty(n, dtype=np.int64)
        self.bucket_start = np.empty((1 << self.table_bits) + 1, dtype=np.int64)
        self.cursor = np.empty(1 << self.table_bits, dtype=np.int64)
        self.order = np.empty(n, dtype=np.int64)
        self.sorted_x = np.empty((n, 3), dtype=np.float32)
        self.sorted_keys = np.empty(n, dtype=np.int64)
        self.run_start = np.empty(n + 1, dtype=np.int64)
        self.runs = 0
        self._buffers(64)
        self.capacity = capacity  # the first width, which the table doubles from and narrows back to
        self.table = np.empty((n, capacity + 1), dtype=np.int32)  # the last column is _query's scratch
        self.counts = np.empty(n, dtype=np.int32)

    @staticmethod
    def footprint(n, radius, name):
        """Its bytes per particle (footprint.Part list) for n particles (None: many) and a radius in spacings:
        the table as wide as a squeezed body's neighbours need (capacity doubled from CAPACITY, as query grows
        it), the hash table's slots, the sort's arrays, and the per-thread candidate scratch (a fixed size,
        so per particle only when n is known): 27 cells of the longest run, doubled (sort), a run being up to
        ceil(radius) + 1 sites a side when sites sit on cell faces and rounding puts them either way."""
        width = CAPACITY
        while width < NEIGHBOUR_MARGIN * lattice_neighbours(radius):
            width *= 2
        slots = 16 * (1 << table_bits(n)) / n if n else 16 * 4 * 2 ** 0.5  # between 4 and 8 per particle
        candidates = 2 * 27 * (math.ceil(radius) + 1) ** 3
        scratch = numba.config.NUMBA_NUM_THREADS * candidates * (12 + 4 + 4) / n if n else 0.0
        return [Part(f'{name}: table ({width} wide), counts', 4 * (width + 1) + 4),
                Part(f'{name}: cells, keys, slots, order, sorted positions and keys, runs',
                     24 + 8 + 8 + 8 + 12 + 8 + 8 + slots),
                Part(f'{name}: candidate scratch (positions, indices, distances per thread)', scratch)]

    def _buffers(self, size):
        """Per-thread candidate scratch (coordinates as rows, so each loop reads one stream)."""
        threads = numba.config.NUMBA_NUM_THREADS
        self.buf_x = np.empty((threads, 3, size), dtype=np.float32)
        self.buf_i = np.empty((threads, size), dtype=np.int32)
        self.buf_d = np.empty((threads, size), dtype=np.float32)

    def build(self, x):
        """Find the neighbours of every particle of x (N x 3, C-contiguous)."""
        n = self.cells.shape[0]
        if x.shape != (n, 3):
            raise ValueError(f'positions must have shape ({n}, 3), got {x.shape}')
        if n == 0:
            return self
        self.sort(x)
        self.query()
        return self

    def sort(self, x):
        """The first half of build: particles sorted into cell runs, positions gathered."""
        _assign_cells(x, self.inv_cell, self.cells, self.keys)
        _bounds(self.cells, self.box)
        self.n_slots = _fit_table(self.box, self.table_bits, self.geometry)
        _assign_slots(self.cells, self.geometry, self.slots)
        _counting_sort(self.slots, self.keys, self.n_slots, self.bucket_start, self.cursor, self.order)
        self.runs, longest = _find_runs(x, self.order, self.keys, self.sorted_x, self.sorted_keys,
                                        self.run_start)
        if 27 * longest > self.buf_i.shape[1]:  # no 27 cells hold more than 27 of the longest run
            self._buffers(2 * 27 * longest)

    def query(self):
        """The second half of build: each particle's row of the table, grown if too narrow, and narrowed back
        toward the first width once the widest row fills at most NARROW of a narrower one (a pile-up that
        widened it is over: the memory goes back, the rows are denser in the cache - the default step 3-10%
        faster after its impact at 49 columns than at 97 - and the margin keeps a width from changing at every
        query)."""
        most = self._query()
        capacity = self.table.shape[1] - 1
        if most > capacity:
            while capacity < most:
                capacity *= 2
        elif capacity > self.capacity:
            fits = self.capacity
            while NARROW * fits < most:
                fits *= 2
            if fits >= capacity:
                return
            capacity = fits
        else:
            return
        self.table = np.empty((self.cells.shape[0], capacity + 1), dtype=np.int32)  # + the scratch column
        self._query()

    def _query(self):
        return _query(self.radius, self.runs, self.run_start, self.order, self.cells, self.geometry,
                      self.bucket_start, self.sorted_x, self.sorted_keys, self.buf_x, self.buf_i, self.buf_d,
                      self.table, self.counts)

    def neighbors_of(self, i):
        """The neighbour indices of particle i (a view, for tests and metrics)."""
        return self.table[i, :self.counts[i]]
