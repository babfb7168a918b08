"""Processes that end when they should: a worker that ends with its parent, and a sweep task run in
a process of its own so that its time limit can end it whatever it is doing.

A run can sit in a native call (a QP backend iterating) that holds the interpreter, where neither
a signal handler nor a thread can stop it; a process can always be ended.  :func:`run_task_limited`
runs one sweep task (:func:`sqpglide.runs.sweep.run_task`) in a child interpreter, reads its
record from the child's standard output, and after ``time_limit`` seconds kills the child and
returns a record with status "time limit" instead.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from contextlib import contextmanager

#: prctl(2) option: the signal a process gets when its parent ends
PR_SET_PDEATHSIG = 1
#: the line of the child's standard output that carries the task's record (a backend may print
#: lines of its own there)
RECORD_MARK = "sqpglide-task-record "
#: the status of a task its time limit ended
TIME_LIMIT = "time limit"


class Terminated(Exception):
    """SIGTERM, turned into an exception so that the work in progress unwinds like on Ctrl-C."""


@contextmanager
def terminate_as_exception():
    """Within: SIGTERM raises :class:`Terminated` (in the main thread; elsewhere SIGTERM is left
    alone)."""
    def handler(signum, frame):
        raise Terminated()
    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:        # not the main thread: leave SIGTERM alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextmanager
def signals_deferred():
    """SIGINT and SIGTERM held while the block runs and delivered when it ends: for the steps a
    signal must not cut in half (Dask builds a future in several steps, and one interrupted
    half-way fails again when it is collected).  The Python-level handlers are replaced by ones
    that only note the signal, and the noted ones are raised again once the old handlers are
    back.  (Blocking the signals with pthread_sigmask is not enough: it holds them for the
    calling thread only, the kernel then hands them to another one, Dask's event loop, and
    Python still runs the handler in the main thread, in the middle of the block.)  Outside the
    main thread the block runs as it is."""
    held = (signal.SIGINT, signal.SIGTERM)
    caught: list = []
    try:
        previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in held}
    except ValueError:        # not the main thread: Python delivers no signal here anyway
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(caught):
            signal.raise_signal(s)


def end_with_parent() -> None:
    """Ask the kernel to send this process SIGTERM when its parent ends (Linux; elsewhere a
    no-op): a worker whose parent was killed outright does not run on."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def run_task_limited(task, time_limit: float) -> dict:
    """The record of sweep task ``task`` run in a child process, or, when it has not finished after
    ``time_limit`` seconds, a record with status :data:`TIME_LIMIT` and its diagnosis (the child
    killed, its worker free for the next task)."""
    from .sweep import task_fields
    t0 = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "sqpglide.runs.processes"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = child.communicate(json.dumps(task_fields(task)), timeout=time_limit)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        return _unfinished(task, TIME_LIMIT, f"the task did not finish in {time_limit:g} s (its time limit) "
                           "and was stopped", t0)
    lines = [ln for ln in out.splitlines() if ln.startswith(RECORD_MARK)]
    if child.returncode != 0 or not lines:
        last = (err.strip().splitlines() or [f"exit status {child.returncode}"])[-1]
        return _unfinished(task, "failed", f"the task's process ended without a record: {last}", t0)
    return json.loads(lines[-1][len(RECORD_MARK):])


def _unfinished(task, status: str, error: str, t0: float) -> dict:
    """The record of a task whose process gave none."""
    return {"task": task.id, "k": task.k, "CD0": task.CD0, "settings": dict(task.settings),
            "status": status, "error": error, "wall_time_s": time.perf_counter() - t0}


def _child() -> None:
    """The child of :func:`run_task_limited`: a task's fields on stdin, its record on stdout."""
    from .store import jsonable
    from .sweep import run_task, task_from_fields
    end_with_parent()
    task = task_from_fields(json.loads(sys.stdin.read()))
    rec = run_task(task)
    print(RECORD_MARK + json.dumps(rec, default=jsonable, allow_nan=True), flush=True)


if __name__ == "__main__":
    _child()
