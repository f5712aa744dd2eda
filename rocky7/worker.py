"""One worker process for the parts of a ``rocky7 run`` that can go on beside the simulation.

The machine has two cores and a run's simulation uses one.  ``rocky7 run`` starts one worker at
once and hands it the run folder's figures as they come (rocky7.draw.pictures): matplotlib's
import and the drawing then overlap the run.  What the worker does is what the run would otherwise
do itself, with the same functions: results are the same byte for byte.  A worker that cannot be
started (inside a daemonic batch worker, say) or that dies means the run does the work itself.

(Generating the terrain in the worker while the run loads the rover's software was measured and
dropped: the worker's own start and imports, about 0.6 s, took as long as the work it would have
overlapped.)

The worker is a fresh interpreter (``python -m rocky7.worker``) started with :mod:`subprocess`, which is
safe whatever threads OpenCV, numba or NumPy have started in the run.  Jobs and answers are pickled frames
on two pipes of its own.  :meth:`WorkerProcess.close` ends it and waits for it, so no child of the command
outlives it (multiprocessing's ``spawn`` would also leave its resource-tracker process behind, a zombie once
the command has returned).
"""

from __future__ import annotations

import json
import os
import pickle
import struct
import subprocess
import sys
from collections.abc import Callable
from typing import Any, BinaryIO

_HEADER = struct.Struct("!Q")  # the length of the pickled frame that follows
WORKER_ENV = "ROCKY7_WORKER_PROCESS"  # set to "1" in the worker's environment


class _Channel:
    """Length-prefixed pickle frames over a pair of pipe ends."""

    def __init__(self, rfd: int, wfd: int) -> None:
        self._r: BinaryIO = os.fdopen(rfd, "rb")
        self._w: BinaryIO = os.fdopen(wfd, "wb")

    def send(self, obj: Any) -> None:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self._w.write(_HEADER.pack(len(data)) + data)
        self._w.flush()

    def recv_bytes(self) -> bytes:
        head = self._r.read(_HEADER.size)
        if len(head) < _HEADER.size:
            raise EOFError("the other end closed the channel")
        (n,) = _HEADER.unpack(head)
        data = self._r.read(n)
        if len(data) < n:
            raise EOFError("the other end closed the channel in the middle of a frame")
        return data

    def recv(self) -> Any:
        return pickle.loads(self.recv_bytes())

    def close(self) -> None:
        for f in (self._w, self._r):
            try:
                f.close()
            except OSError:
                pass


def _serve(conn: Any) -> None:
    """The worker's loop: run each job sent, send back (True, result) or (False, exception)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle; it ends this process
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        except Exception as e:  # noqa: BLE001 - a job that does not unpickle here: its answer is this error
            conn.send((False, RuntimeError(f"the worker process could not read a job: {type(e).__name__}: {e}")))
            continue
        if msg is None:
            return
        fn, args, kwargs = msg
        try:
            reply = (True, fn(*args, **kwargs))
        except Exception as e:  # noqa: BLE001 - sent back to be raised in the run
            reply = (False, e)
        try:
            conn.send(reply)
        except Exception as e:  # noqa: BLE001 - a result or an exception that does not pickle
            conn.send((False, RuntimeError(f"{type(e).__name__}: {e} (in the worker process)")))


class Job:
    """A job sent to the worker; ``result()`` waits for it (jobs finish in the order sent)."""

    def __init__(self, worker: WorkerProcess) -> None:
        self._worker = worker
        self.done = False
        self.ok = False
        self.value: Any = None

    def result(self) -> tuple[bool, Any]:
        """(True, value) once finished; (False, None) when the worker died first.  An exception the
        job raised is raised here."""
        self._worker._collect(self)
        if not self.done:
            return False, None
        if not self.ok:
            raise self.value
        return True, self.value


class WorkerProcess:
    """One worker process (``python -m rocky7.worker``) running jobs in the order they are submitted."""

    def __init__(self) -> None:
        job_r, job_w = os.pipe()  # jobs: this process writes, the worker reads
        ans_r, ans_w = os.pipe()  # answers: the worker writes, this process reads
        # the worker imports this very rocky7 (the folder this module's package is in goes first on its path;
        # -P: no working directory before it, where another checkout's rocky7 would shadow this one)
        here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env = dict(os.environ)
        env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        env[WORKER_ENV] = "1"  # how code running in the worker can tell (tests)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-P", "-m", "rocky7.worker", str(job_r), str(ans_w), json.dumps(sys.path)],
                pass_fds=(job_r, ans_w),
                stdin=subprocess.DEVNULL, close_fds=True, env=env)
        except BaseException:
            for fd in (job_r, job_w, ans_r, ans_w):
                os.close(fd)
            raise
        os.close(job_r)
        os.close(ans_w)
        self._conn = _Channel(ans_r, job_w)
        self._pending: list[Job] = []
        self._broken = False

    @property
    def pid(self) -> int:
        return self._proc.pid

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Job | None:
        """``fn(*args, **kwargs)`` in the worker (a module-level function, picklable arguments), or
        None when the worker is gone (the caller then does the work itself)."""
        if self._broken:
            return None
        try:
            self._conn.send((fn, args, kwargs))
        except (OSError, EOFError, ValueError):
            self._broken = True
            return None
        job = Job(self)
        self._pending.append(job)
        return job

    def _collect(self, job: Job) -> None:
        while not job.done and not self._broken and self._pending:
            try:
                ok, value = self._conn.recv()
            except (EOFError, OSError, pickle.UnpicklingError):
                self._broken = True  # the worker died: every job not finished stays not done
                return
            first = self._pending.pop(0)
            first.done, first.ok, first.value = True, ok, value

    def close(self) -> None:
        """Wait for every job, then end the worker at once and reap it: it has nothing left to do, and its
        interpreter's tear-down (50 ms or more) is of no use to the run."""
        for job in list(self._pending):
            self._collect(job)
        self._conn.close()
        if self._proc.poll() is None:
            self._proc.terminate()
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def start_worker(warm_up: Callable[[], Any] | None = None) -> WorkerProcess | None:
    """A worker, or None where no child process can be started (e.g. inside a daemonic process).
    ``warm_up``: a first job (its imports, say), sent at once."""
    try:
        worker = WorkerProcess()
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return None
    if warm_up is not None:
        worker.submit(warm_up)
    return worker


def result_or_none(job: Job | None) -> tuple[bool, Any]:
    """(True, value) from a finished job; (False, None) when there is none or the worker died
    before finishing it.  An exception the job raised is raised here."""
    if job is None:
        return False, None
    return job.result()


__all__ = ["WorkerProcess", "Job", "start_worker", "result_or_none"]


def _main(argv: list[str]) -> None:
    """The worker's entry point: ``python -m rocky7.worker JOB_FD ANSWER_FD SYS_PATH_JSON``: the run's own
    module search path, so that a job's function imports here as it does in the run (as ``spawn`` does)."""
    sys.path[:] = [p for p in json.loads(argv[2]) if isinstance(p, str)] + [p for p in sys.path if p]
    _serve(_Channel(int(argv[0]), int(argv[1])))


if __name__ == "__main__":
    _main(sys.argv[1:])
