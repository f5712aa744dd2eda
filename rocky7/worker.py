"""One worker process for the parts of a ``rocky7 run`` that can go on beside the simulation.

The machine has two cores and a run's simulation uses one.  ``rocky7 run`` starts one worker at
once and hands it the run folder's figures as they come (rocky7.draw.pictures): matplotlib's
import and the drawing then overlap the run.  What the worker does is what the run would otherwise
do itself, with the same functions: results are the same byte for byte.  A worker that cannot be
started (inside a daemonic batch worker, say) or that dies means the run does the work itself.

(Generating the terrain in the worker while the run loads the rover's software was measured and
dropped: the worker's own start and imports, about 0.6 s, took as long as the work it would have
overlapped.)

The worker is started with ``spawn`` (a fresh interpreter), which is safe whatever threads OpenCV,
numba or NumPy have started in the run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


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
    """One spawned worker process running jobs in the order they are submitted."""

    def __init__(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), name="rocky7-worker", daemon=True)
        self._proc.start()
        child.close()
        self._pending: list[Job] = []
        self._broken = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Job | None:
        """``fn(*args, **kwargs)`` in the worker (a module-level function, picklable arguments), or
        None when the worker is gone (the caller then does the work itself)."""
        if self._broken:
            return None
        try:
            self._conn.send((fn, args, kwargs))
        except (OSError, EOFError):
            self._broken = True
            return None
        job = Job(self)
        self._pending.append(job)
        return job

    def _collect(self, job: Job) -> None:
        while not job.done and not self._broken and self._pending:
            try:
                ok, value = self._conn.recv()
            except (EOFError, OSError):
                self._broken = True  # the worker died: every job not finished stays not done
                return
            first = self._pending.pop(0)
            first.done, first.ok, first.value = True, ok, value

    def close(self) -> None:
        """Wait for every job, then end the worker at once: it has nothing left to do, and its
        interpreter's tear-down (50 ms or more) is of no use to the run."""
        for job in list(self._pending):
            self._collect(job)
        self._conn.close()
        self._proc.terminate()
        self._proc.join(timeout=5)


def start_worker(warm_up: Callable[[], Any] | None = None) -> WorkerProcess | None:
    """A worker, or None where no child process can be started (e.g. inside a daemonic process).
    ``warm_up``: a first job (its imports, say), sent at once."""
    try:
        worker = WorkerProcess()
    except (OSError, RuntimeError, AssertionError):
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
