"""glibc's allocator, set for a node that runs for hours. By default glibc
gives threads up to 8 x cores arenas (DDS, the executor, numba's and the
mesh worker's I/O threads each take one) and keeps what they free: in
five-minute keyframe churns the node's resident memory grew 19% with the
default arenas and 7% with two. Two arenas, and the free pages handed back
to the system every TRIM_EVERY seconds (those of a neighbour table narrowed
after a pile-up among them, when glibc kept it on its heap: docs/sim_node.md).
Elsewhere (musl, macOS) both are no-ops."""
import ctypes
import ctypes.util

M_ARENA_MAX = -8  # mallopt's parameter number (malloc.h)
ARENAS = 2
TRIM_EVERY = 10.0  # s of wall time between two trims


def _libc():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6')
    except OSError:
        return None
    return libc if hasattr(libc, 'mallopt') and hasattr(libc, 'malloc_trim') else None


LIBC = _libc()


def cap_arenas(arenas=ARENAS):
    """At most `arenas` malloc arenas from now on (call it before the threads start); whether it took."""
    return LIBC is not None and LIBC.mallopt(M_ARENA_MAX, arenas) == 1


def trim():
    """Hand the allocator's free pages back to the system; whether any were."""
    return LIBC is not None and LIBC.malloc_trim(0) == 1
