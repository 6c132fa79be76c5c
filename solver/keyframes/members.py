"""The particles one keyframe controller steers: every particle of the run (body None: the State's own arrays,
nothing copied, today's single-body case) or one body's, found by their body label after every reorder and
gathered into compact scratch for the steering kernels, the velocity change scattered back."""
import numpy as np
from numba import njit


@njit(cache=True)
def _select(labels, body, out):
    """out[:k] = the slots whose label is `body`, in slot order; returns k."""
    k = 0
    for i in range(labels.shape[0]):
        if labels[i] == body:
            if k < out.shape[0]:
                out[k] = i
            k += 1
    return k


@njit(cache=True)
def gather(source, slots, out):
    """out[j] = source[slots[j]]: the members' rows, compact (serial: a copy, not worth a parallel launch)."""
    for j in range(slots.shape[0]):
        for a in range(source.shape[1]):
            out[j, a] = source[slots[j], a]


@njit(cache=True)
def gather_two(x, v, slots, out_x, out_v):
    """gather of the positions and the velocities in one pass."""
    for j in range(slots.shape[0]):
        i = slots[j]
        for a in range(3):
            out_x[j, a] = x[i, a]
            out_v[j, a] = v[i, a]


@njit(cache=True)
def scatter(compact, slots, out):
    """out[slots[j]] = compact[j]: the members' rows put back."""
    for j in range(slots.shape[0]):
        for a in range(compact.shape[1]):
            out[slots[j], a] = compact[j, a]


class Members:
    """Where the steered particles are now. `x`, `v`, `mass` (and `dv(full)`) are the State's arrays for every
    particle, else compact copies: `locate()` after each reorder (Controller.state_changed), `gather_state()`
    each substep; `slots` is None for every particle."""

    def __init__(self, state, body=None):
        self.state, self.body = state, body
        if body is None:  # the arrays are the State's for its whole life (reorders permute them in place)
            self.count, self.slots, self._dv = state.count, None, None
            self.x, self.v, self.mass = state.x, state.v, state.mass
            return
        self.count = int(np.count_nonzero(state.body == body))
        if self.count == 0:
            raise ValueError(f'body {body} has no particles')
        self.slots = np.empty(self.count, dtype=np.int64)
        self.x = np.empty((self.count, 3), dtype=state.x.dtype)
        self.v = np.empty_like(self.x)
        self._dv = np.empty_like(self.x)  # a step's dv has the positions' type
        self.mass = np.empty(self.count, dtype=state.mass.dtype)
        self.locate()

    def locate(self):
        """Find the members' slots again: at the start and after the particles were reordered."""
        if self.slots is None:
            return
        found = _select(self.state.body, self.body, self.slots)
        if found != self.count:
            raise RuntimeError(f'body {self.body} has {found} particles where its keyframes were sampled for '
                               f'{self.count}')
        gather(self.state.mass.reshape(-1, 1), self.slots, self.mass.reshape(-1, 1))

    def gather_state(self):
        """The members' positions and velocities as they are now (every substep: they move)."""
        if self.slots is not None:
            gather_two(self.state.x, self.state.v, self.slots, self.x, self.v)

    def rows(self, full, out):
        """The members' rows of a per-particle array into `out` (the array itself for every particle)."""
        if self.slots is None:
            return full
        gather(full, self.slots, out)
        return out

    def dv(self, full):
        """The members' rows of a step's dv, compact (full itself for every particle); put_dv writes them back."""
        return self.rows(full, self._dv)

    def put_dv(self, compact, full):
        if self.slots is not None:
            scatter(compact, self.slots, full)

    def ids(self):
        """The members' step-0 indices in their slot order."""
        return self.state.ids if self.slots is None else self.state.ids[self.slots]
