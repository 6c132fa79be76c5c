"""Pair every simulation particle with exactly one keyframe particle (a
bijection) near the minimum total squared distance.

1. Align: both sets are centred (and, optionally, turned so their principal
   axes agree, trying the four proper sign choices).
2. Sliced optimal transport: a copy of the body is moved, many times, along a
   random direction so that its projection matches the keyframe's
   projection in sorted order; it flows onto the keyframe's distribution.
3. Greedy pairing: each moved particle takes its nearest free keyframe
   particle, shortest pairs first (k-d tree), so it is a bijection.
4. Repair: two particles swap partners wherever that lowers the true cost
   (2-opt over each particle's nearest body neighbours and the owners of the
   keyframe particles nearest its partner), until no swap helps.

O(N log N) per slice; 100k particles pair in about 5 s here. Within 5% of
the exact assignment on the tested cases (scipy's linear_sum_assignment)."""
import numpy as np
from numba import njit
from scipy.spatial import cKDTree


def _principal_axes(points):
    _, vecs = np.linalg.eigh(np.cov(points.T))
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] = -vecs[:, 0]
    return vecs


def _sliced_flow(source, target, slices, rng):
    y = source.copy()
    for _ in range(slices):
        theta = rng.normal(size=3)
        theta /= np.linalg.norm(theta)
        py, pt = y @ theta, target @ theta
        iy, it = np.argsort(py), np.argsort(pt)
        y[iy] += np.outer(pt[it] - py[iy], theta)
    return y


@njit(cache=True)
def _claim(order, todo, idx, perm, free):
    """Shortest candidate pairs first (`order`: the flat indices of the (todo x k) candidates, sorted by
    distance), each moved point todo[r] takes its candidate idx[r, c] if both are still free. Serial: a claim
    decides every later one. In Python this loop was 8 million iterations and 110 s at 1M particles."""
    k = idx.shape[1]
    for flat in order:
        r, c = flat // k, flat % k
        i, j = todo[r], idx[r, c]
        if perm[i] < 0 and free[j]:
            perm[i] = j
            free[j] = False


def _greedy_pairs(moved, target, k=8):
    """Nearest free target for each moved point, shortest pairs first."""
    n = len(moved)
    perm = np.full(n, -1, dtype=np.int64)
    free = np.ones(n, dtype=bool)
    todo = np.arange(n)
    while len(todo):
        pool = np.nonzero(free)[0]
        kk = min(k, len(pool))
        dist, idx = cKDTree(target[pool]).query(moved[todo], k=kk)
        dist, idx = dist.reshape(len(todo), kk), pool[idx.reshape(len(todo), kk)]
        order = np.argsort(dist, axis=None, kind='stable')
        _claim(order, todo, idx, perm, free)
        todo = np.nonzero(perm < 0)[0]
        k *= 2
    return perm


@njit(cache=True, inline='always')
def _swap_gain(source, target, perm, i, j):
    ti, tj = perm[i], perm[j]
    now = 0.0
    then = 0.0
    for a in range(3):
        now += (source[i, a] - target[ti, a]) ** 2 + (source[j, a] - target[tj, a]) ** 2
        then += (source[i, a] - target[tj, a]) ** 2 + (source[j, a] - target[ti, a]) ** 2
    return now - then


@njit(cache=True)
def _two_opt(source, target, body_partners, target_partners, perm, max_passes):
    """Swap targets between two particles while the total cost drops. Each
    particle tries its nearest body neighbours and the owners of the targets
    nearest its own target."""
    owner = np.empty_like(perm)
    for i in range(perm.shape[0]):
        owner[perm[i]] = i
    swaps = 0
    for _ in range(max_passes):
        changed = 0
        for i in range(source.shape[0]):
            for kk in range(body_partners.shape[1] + target_partners.shape[1]):
                if kk < body_partners.shape[1]:
                    j = body_partners[i, kk]
                else:
                    j = owner[target_partners[perm[i], kk - body_partners.shape[1]]]
                if j != i and _swap_gain(source, target, perm, i, j) > 1e-15:
                    perm[i], perm[j] = perm[j], perm[i]
                    owner[perm[i]] = i
                    owner[perm[j]] = j
                    changed += 1
        swaps += changed
        if changed == 0:
            break
    return swaps


def cost(source, target, perm):
    """Total squared distance of a pairing."""
    return float(np.sum((source - target[perm]) ** 2))


def correspond(source, target, principal=False, slices=64, partners=12, seed=0, restarts=None):
    """perm with perm[i] = the keyframe particle paired with body particle i.

    The flow's random directions leave a local optimum that varies by a few
    percent between seeds on small sets, so up to 20,000 particles the best of
    3 seeds is kept (`restarts`, None: that rule); larger sets vary less and
    pay for one.

    The cost is measured after centring both sets (and, with `principal`,
    after turning the keyframe onto the body's principal axes), so the
    pairing matches shapes rather than positions."""
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 3:
        raise ValueError(f'need two N x 3 sets of equal size, got {source.shape} and {target.shape}')
    xs = source - source.mean(axis=0)
    ts = target - target.mean(axis=0)
    rng = np.random.default_rng(seed)
    candidates = [ts]
    if principal:  # R = Px F Pt^T turns the keyframe's axes onto the body's, F a proper sign choice
        px, pt = _principal_axes(xs), _principal_axes(ts)
        flips = [np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
        candidates = [ts @ (px @ f @ pt.T).T for f in flips]
    best = None
    k = min(partners + 1, len(xs))
    body_partners = np.ascontiguousarray(cKDTree(xs).query(xs, k=k)[1].reshape(len(xs), -1), dtype=np.int64)
    tries = restarts if restarts is not None else (3 if len(xs) <= 20000 else 1)
    for cand in candidates:
        target_partners = np.ascontiguousarray(cKDTree(cand).query(cand, k=k)[1].reshape(len(xs), -1),
                                               dtype=np.int64)
        for _ in range(tries):
            perm = _greedy_pairs(_sliced_flow(xs, cand, slices, rng), cand)
            _two_opt(xs, cand, body_partners, target_partners, perm, 50)
            c = cost(xs, cand, perm)
            if best is None or c < best[0]:
                best = (c, perm)
    return best[1]
