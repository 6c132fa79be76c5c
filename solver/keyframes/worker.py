"""Keyframe work that must neither stall the step nor take the machine with it,
done in a child process: sampling a mesh that another node sent (parsing an
untrusted file), pairing the body with a keyframe, and filling a mesh body
spawned at run time (sim_node's ~/spawn).

One child runs one job at a time (pairings first, they gate a segment) as an
ordinary process at nice NICE: sharing a core with the solver it gets about
two fifths of it (the solver keeps the rest), and beside other busy processes
of normal priority two fifths of the core it shares with one, so it neither
takes the solver's core nor starves on a loaded machine (under SCHED_IDLE it
never ran beside one other busy process; at nice 5, a quarter of a core, it
fell behind a keyframe every 1.5 s beside two). When a job's keyframe comes
near its target time the step waits for it (deadline.py), and the cores the
solver leaves go to it. It has one thread
(no OpenMP threads of its own spinning beside the solver's), loads its kernels
before its first job, and has an address-space limit of `memory_bytes` over
what it holds then. A job is measured in the child's own CPU time: one that
uses more than `seconds` of it is ended for its mesh's cost; one that waited
WAIT_FACTOR times that in wall time without using it is ended for the
machine's load, the figures in the reason. Ending a job kills the child, which
is started again for the next job. Results come back as arrays (pickled over a
socket); a job's failure is a KeyframeError carrying the reason."""
import os
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from multiprocessing.connection import Connection

from .keyframe import KeyframeError

NICE = 2          # CFS weight 655 against the solver's 1024: two fifths of a shared core, never none
WAIT_FACTOR = 10  # wall seconds a job may wait per CPU second of its limit before the load ends it
TICK = os.sysconf('SC_CLK_TCK')


def load_text():
    """The machine's load in words, for a reason that blames it."""
    return f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores'


class Job:
    """A submitted piece of work; done() polls the worker without waiting."""

    def __init__(self, worker, kind, args):
        self.worker, self.kind, self.args = worker, kind, args
        self.created = time.monotonic()
        self.ended = None  # monotonic time it finished, failed or was cancelled
        self.started = None  # monotonic time it was handed to the child
        self.cpu_start = None  # the child's CPU seconds when it took the job (None until it has)
        self.cpu_seconds = 0.0  # the child's CPU time on it, so far or in all
        self.wall_seconds = 0.0  # wall time since it was handed over, so far or in all
        self.thread, self.reply = None, None  # the exchange with the child; (ok, value), None if it died
        self._finished = False
        self._value, self._error = None, None

    def done(self):
        if not self._finished:
            self.worker.poll()
        return self._finished

    def result(self):
        """The job's value; KeyframeError with the reason if it failed."""
        if not self._finished:
            raise RuntimeError('job not finished')
        if self._error is not None:
            raise KeyframeError(self._error)
        return self._value

    def figures(self):
        """What the job cost and waited, in words: for reasons that must say whether the mesh or the machine
        was slow."""
        waited = (self.ended or time.monotonic()) - self.created
        return f'{self.cpu_seconds:.1f} s of CPU in {waited:.1f} s of wall time since it was sent; {load_text()}'

    def _finish(self, value=None, error=None):
        self._finished, self._value, self._error = True, value, error
        self.ended = time.monotonic()
        self.args = None


def _allocate_blas_buffers():
    """Make OpenBLAS take its work buffers now, under no limit: it allocates them at its first call, in a
    size that depends on the processor, and exits the process (not a MemoryError) if that fails, so under
    the address-space limit a job's first product would kill the worker on some machines."""
    import numpy as np

    a = np.ones((64, 64))
    a @ a
    np.linalg.svd(a[:8, :8])


def load_kernels():
    """Compile (a first run) or load the kernels of both kinds of job on a tiny box, closed (embree's inside
    test) and open (winding numbers): in the child before its first job and under no limit, and in the
    set-up (scripts/compile_kernels.py), so that a fresh clone's first keyframe costs what a later one costs."""
    import trimesh

    from .correspondence import correspond
    from .mesh_fill import inside, sample_exact

    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    points = sample_exact(box, 64)[0]
    inside(trimesh.Trimesh(box.vertices, box.faces[2:]), points)
    correspond(points, points[::-1].copy())
    correspond(points, points + 0.01, principal=True)


def _serve(conn, memory_bytes):
    """The child's loop: (kind, args) in, 'started' then (True, value) or (False, reason) out."""
    import resource
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C in the terminal is the parent's to handle
    os.nice(NICE)
    from .correspondence import correspond
    from .sampling import sample_keyframe

    _allocate_blas_buffers()
    load_kernels()
    with open('/proc/self/statm') as f:
        size = int(f.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (size + memory_bytes, size + memory_bytes))
    from ..bodies import mesh as fill_body
    from ..schema import SceneError
    work = {'sample': sample_keyframe, 'pair': lambda s, t, p: correspond(s, t, principal=p),
            'body': lambda path, scale, spacing, limits: fill_body(path, (0.0, 0.0, 0.0), scale, spacing, 'spawn',
                                                                   limits=limits)}
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return  # the parent is gone
        if job is None:
            return
        kind, args = job
        conn.send('started')
        try:
            reply = (True, work[kind](*args))
        except (KeyframeError, SceneError) as exc:
            reply = (False, str(exc))
        except MemoryError:
            reply = (False, f'the mesh work needed more than {memory_bytes >> 20} MiB '
                            '(max_mesh_memory_mb); use a smaller or simpler mesh')
        except Exception as exc:  # an unreadable file can fail in any library below
            reply = (False, f'the mesh could not be used: {type(exc).__name__}: {exc}')
        try:
            conn.send(reply)
        except MemoryError:
            conn.send((False, f'the result needed more than {memory_bytes >> 20} MiB (max_mesh_memory_mb)'))


def stat_fields(pid='self'):
    """The fields of /proc/<pid>/stat after the command name (field 3 of stat(5) is the first); OSError once
    the process is gone."""
    with open(f'/proc/{pid}/stat') as f:
        return f.read().rsplit(')', 1)[1].split()


def process_cpu_seconds(pid):
    """User and system CPU seconds of process `pid` (all its threads), from /proc; None once it is gone."""
    try:
        fields = stat_fields(pid)
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK  # utime and stime, fields 14 and 15 of stat(5)


class MeshWorker:
    def __init__(self, seconds=30.0, memory_bytes=1 << 30):
        self.seconds = seconds  # CPU seconds a job may use
        self.memory_bytes = memory_bytes
        self._queue = deque()
        self._running = None
        self._proc = self._conn = None
        self.restarts = 0

    def start(self):
        """Start the child now (it takes a few seconds to import and load its kernels), rather than at the
        first job.

        A fresh interpreter (never a fork of a process with DDS threads), which
        imports only this module, whatever the parent's main module is."""
        if self._proc is None:
            mine, theirs = socket.socketpair()
            env = dict(os.environ, NUMBA_NUM_THREADS='1', OMP_NUM_THREADS='1', OPENBLAS_NUM_THREADS='1',
                       PYTHONPATH=os.pathsep.join(p for p in sys.path if p))  # this module, wherever it came from
            self._proc = subprocess.Popen([sys.executable, '-m', __name__, str(theirs.fileno()), str(self.memory_bytes)],
                                          pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, env=env)
            theirs.close()
            self._conn = Connection(os.dup(mine.fileno()))
            mine.close()
        return self

    def sample(self, keyframe, count, spacing, limits):
        return self._submit(Job(self, 'sample', (keyframe, count, spacing, limits)))

    def fill(self, path, scale, spacing, limits):
        """A spawned mesh body's particles (bodies.mesh), centred on the origin."""
        return self._submit(Job(self, 'body', (path, scale, spacing, limits)))

    def pair(self, source, target, principal=False):
        job = Job(self, 'pair', (source, target, principal))
        self._queue.appendleft(job)  # a segment waits for it
        self.poll()
        return job

    def _submit(self, job):
        self._queue.append(job)
        self.poll()
        return job

    def cancel(self, job):
        """Forget a job: dropped if it has not started, its result discarded if it has."""
        if job in self._queue:
            self._queue.remove(job)
        job._finish(error='cancelled')

    def pending(self):
        return len(self._queue) + (self._running is not None)

    def wait(self, timeout):
        """Block up to `timeout` s for the running job to come back (for a step that waits for it), then poll."""
        job = self._running
        if job is not None and job.thread is not None:
            job.thread.join(timeout)
        self.poll()

    def poll(self):
        """Collect a finished job, end one over its CPU time (its mesh's cost) or its wait (the machine's
        load), hand the next one over. Never waits: each job's bytes go to the child and back on a thread
        of their own (the child, at a low priority, may take a while to read a large request or to write a
        large result)."""
        job = self._running
        if job is not None:
            self._measure(job)
            if not job.thread.is_alive():
                self._running = None
                if job.reply is None:
                    self._fail(job, f'the mesh worker died (exit code {self._proc.poll()}) while working on '
                                    f'it ({job.figures()}); the mesh is too large or malformed')
                elif not job._finished:  # not cancelled meanwhile
                    ok, value = job.reply
                    job._finish(*((value, None) if ok else (None, value)))
            elif job.cpu_seconds > self.seconds:
                self._fail(job, f'the mesh work took longer than max_mesh_seconds = {self.seconds:g} s of CPU time '
                                f'and was stopped ({job.figures()}): the mesh itself costs too much (an open mesh '
                                'costs particles x faces to fill: close or decimate it)')
            elif job.wall_seconds > WAIT_FACTOR * self.seconds:
                self._fail(job, f'the mesh work waited {job.wall_seconds:.1f} s for the CPU and was stopped '
                                f'({job.figures()}; it may use max_mesh_seconds = {self.seconds:g} s of CPU within '
                                f'{WAIT_FACTOR} times that of wall time): the machine is too busy, not the mesh '
                                'too costly; send it again when the load is lower')
        if self._running is None and self._queue:
            job = self._queue.popleft()
            if self._proc is not None and self._proc.poll() is not None:
                self._stop_child()  # it died while idle: start another
            self.start()
            job.started = time.monotonic()
            job.thread = threading.Thread(target=self._exchange, args=(self._conn, self._proc.pid, job),
                                          daemon=True, name='mesh-worker-io')
            self._running = job
            job.thread.start()

    def _measure(self, job):
        """The running job's wall time since it was handed over and the child's CPU time since it took it."""
        job.wall_seconds = time.monotonic() - job.started
        if job.cpu_start is not None and self._proc is not None:
            now = process_cpu_seconds(self._proc.pid)
            if now is not None:
                job.cpu_seconds = now - job.cpu_start

    @staticmethod
    def _exchange(conn, pid, job):
        try:
            conn.send((job.kind, job.args))
            conn.recv()  # 'started': the child has read the job and begins it
            job.cpu_start = process_cpu_seconds(pid)
            job.reply = conn.recv()
        except (EOFError, OSError):  # killed (over its time) or died
            job.reply = None

    def _fail(self, job, reason):
        self._stop_child()
        self._running = None
        self.restarts += 1
        if not job._finished:
            job._finish(error=reason)

    def _stop_child(self):
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait(timeout=5)
            running = self._running
            if running is not None and running.thread is not None:
                running.thread.join(timeout=1.0)  # it sees the end of the stream, then the socket can close
            self._conn.close()
        self._proc = self._conn = None

    def close(self):
        """Stop the child (at once: its work is not needed any more)."""
        for job in list(self._queue):
            self.cancel(job)
        self._stop_child()


if __name__ == '__main__':
    _serve(Connection(int(sys.argv[1])), int(sys.argv[2]))
