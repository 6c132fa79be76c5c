"""The code before a change as a git worktree of that commit beside this tree, and runs of both in turns,
for the benchmarks that time one against the other (each run in its own process, so each imports its tree)."""
import contextlib
import os
import subprocess
import tempfile


@contextlib.contextmanager
def old_tree(root, rev):
    """The path of a worktree of `rev` (of the repository at `root`), removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        old = os.path.join(tmp, 'old')
        subprocess.run(['git', 'worktree', 'add', '--detach', old, rev], cwd=root, check=True, capture_output=True)
        try:
            yield old
        finally:
            subprocess.run(['git', 'worktree', 'remove', '--force', old], cwd=root, check=True)


def in_turns(cases, run, rounds):
    """{name: [its result in each round]} of run(*args) for each case (name, *args): every case run once
    untimed first (each tree's numba cache compiled before anything is timed), then all of them in turn, each
    round, so that a drift of the machine falls on every case alike."""
    for _, *args in cases:
        run(*args)
    runs = {name: [] for name, *_ in cases}
    for _ in range(rounds):
        for name, *args in cases:
            runs[name].append(run(*args))
    return runs


def same_frames(rows, what):
    """0 if the first two rows (the old code's run and this tree's of the same case) hashed the same frames,
    else 1; says which."""
    same = rows[0]['sha1 of frames'] == rows[1]['sha1 of frames']
    print(f"{what}'s frames {'are' if same else 'are NOT'} the old code's, bit for bit")
    return 0 if same else 1
