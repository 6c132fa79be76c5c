"""The node's allocator settings (slime_ros.ros.allocator) do what they say, in a process of their own."""
import os
import subprocess
import sys

FRAGMENT = r'''
import sys
sys.path.insert(0, {root!r})
import numpy as np
from slime_ros.ros import allocator

def rss_mb():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * 4096 / 2**20

assert allocator.cap_arenas()
chunks = [np.ones(8000) for _ in range(3000)]  # 64 KB each, under glibc's mmap threshold: from the heap
full = rss_mb()
del chunks[:-1]  # all but the last, which holds the heap's top: no trim of the top can give the rest back
before = rss_mb()
assert allocator.trim()
print(full, before, rss_mb())
'''


def test_a_trim_gives_back_the_pages_freed_inside_the_heap():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    out = subprocess.run([sys.executable, '-c', FRAGMENT.format(root=root)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    full, before, after = map(float, out.stdout.split())
    assert before > 0.8 * full  # the 190 MB freed stay resident until the trim
    assert before - after > 150.0  # most of them go back with it
