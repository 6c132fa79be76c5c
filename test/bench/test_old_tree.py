"""bench/old_tree.py: the runs in turns, and the worktree of an older commit."""
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
from old_tree import in_turns, old_tree, same_frames  # noqa: E402


def test_every_case_runs_once_untimed_then_once_a_round_in_turn():
    calls = []
    runs = in_turns([('a', 1), ('b', 2)], lambda x: calls.append(x) or 10 * x, 3)
    assert calls == [1, 2] + [1, 2] * 3
    assert runs == {'a': [10, 10, 10], 'b': [20, 20, 20]}


def test_the_old_tree_is_that_commit_and_is_removed_afterwards():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    head = subprocess.run(['git', 'rev-parse', 'HEAD~1'], cwd=root, capture_output=True, text=True, check=True)
    with old_tree(root, 'HEAD~1') as old:
        here = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=old, capture_output=True, text=True, check=True)
        assert here.stdout == head.stdout
    assert not os.path.exists(old)
    listed = subprocess.run(['git', 'worktree', 'list'], cwd=root, capture_output=True, text=True, check=True)
    assert old not in listed.stdout


def test_same_frames_compares_the_first_two_rows_hashes(capsys):
    assert same_frames([{'sha1 of frames': 'ab'}, {'sha1 of frames': 'ab'}], 'x') == 0
    assert same_frames([{'sha1 of frames': 'ab'}, {'sha1 of frames': 'cd'}], 'x') == 1
    assert "x's frames are the old code's" in capsys.readouterr().out
