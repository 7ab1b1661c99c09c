"""Planning beside the control loop: a worker that answers one query at a time, and the clock that
decides when its answer reaches the robot.

A query (:class:`PlanQuery`: start, goal, a snapshot of the sensed points, clearance, budget, seed)
is handed to a :class:`PlanWorker` and the tick that asked goes on at once; the control loop keeps
its period on the current reference while the worker searches. At most one query is in flight per
worker. The worker runs in its own process by default (``"process"``: OMPL's Python binding calls
back into Python for every state check, so a thread would take the interpreter's lock from the
control loop for most of a query) or in a thread (``"thread"``, cheaper to start, measured in
docs/experiments.md).

When an answer is *available* depends on the clock (:data:`CLOCKS`):

* ``arrival`` — on a robot: the answer is used at the first tick after it arrived; its latency is the
  controller time from the query's tick to that tick.
* ``modelled`` — in simulation, the default: the answer is available ``states_checked /
  STATES_PER_SECOND`` simulated seconds after the query's tick, never earlier, whatever the machine
  does meanwhile, so runs repeat bit for bit. The simulation waits (in wall time, never in simulated
  time) only when its clock would otherwise pass a query whose outcome it does not know yet.
* ``measured`` — in simulation: the answer is available after the wall time the query really took.

A query still without an available answer when the controller's clock passes ``ABANDON_AFTER`` times
its search budget (all its boxes) is abandoned: the worker is told to stop, its answer is thrown
away, and the worker is free for the next query once it has stopped (a process that does not stop
within WORKER_STOP_S is ended by its PID and started again). A process worker is a plain interpreter
that imports this module (``python -c``), not a ``multiprocessing`` child, so nothing of the user's own
main script runs again in it; it ends when its parent's pipe closes.
"""
from __future__ import annotations

import atexit
import logging
import mmap
import os
import pickle
import queue
import struct
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np

from lexstack.dsl.errors import LexstackError

log = logging.getLogger("lexstack.runtime")

#: a query's ``budget`` of one second buys this many state checks (one takes ~100 µs on the UR5); the
#: ``modelled`` clock takes the same rate for a query's latency
STATES_PER_SECOND = 10_000
#: when an answer becomes available: see the module docstring
CLOCKS = ("arrival", "modelled", "measured")
#: where a query runs: see the module docstring
WORKERS = ("process", "thread")
#: a query is abandoned once the controller's clock passes this many times its whole budget (every
#: search box) after its tick without its answer
ABANDON_AFTER = 2.0
#: an abandoned query's process that has not stopped after this long [s] is ended and restarted
WORKER_STOP_S = 2.0
#: an answer whose latency is within this of the time elapsed since its query's tick counts as there [s]
#: (a latency of a whole number of ticks, e.g. 2,500 checks, may differ from the ticks' time by rounding)
LATENCY_TOL = 1e-9
#: how long the simulation sleeps between two looks at a query it waits to decide on [s]
SETTLE_POLL_S = 0.0005


class PlanWorkerError(LexstackError, RuntimeError):
    """The planning worker could not be started or died."""


@dataclass(frozen=True)
class PlanQuery:
    """One planning query, as the worker receives it."""

    number: int             # the query's number within its reference (0, 1, ...)
    start: np.ndarray       # (n,) actuated joints [rad] at the query's tick
    goal: np.ndarray        # (n,) actuated joints [rad]
    points: np.ndarray      # (N, 3) sensed points, world frame [m]: the snapshot the query plans around
    clearance: float        # m
    budget: float           # s of search per box, counted in state checks (STATES_PER_SECOND)
    seed: int


@dataclass(frozen=True)
class PlanAnswer:
    """What the worker made of a query: the planner's result and the wall time it took."""

    number: int
    result: object          # planning.PlanResult
    wall_s: float           # from the worker taking the query to its answer [s]
    finished: float         # time.monotonic() at the answer (one clock for every process of the machine)
    cancelled: bool = False


class QueryProgress:
    """Shared between the worker and the loop: the running query's state checks so far, and whether
    it has been abandoned (the planner stops at its next check). Backed by shared memory for a
    process worker, by plain attributes for a thread."""

    def __init__(self, checks, cancel):
        self._checks, self._cancel = checks, cancel

    @classmethod
    def local(cls) -> "QueryProgress":
        return cls(_Cell(0), _Cell(0))

    @property
    def checks(self) -> int:
        return int(self._checks.value)

    @checks.setter
    def checks(self, value: int) -> None:
        self._checks.value = value

    @property
    def cancelled(self) -> bool:
        return bool(self._cancel.value)

    def cancel(self) -> None:
        self._cancel.value = 1

    def clear(self) -> None:
        self._checks.value = 0
        self._cancel.value = 0


class _Cell:
    def __init__(self, value: int):
        self.value = value


class _MappedCell:
    """One int64 in a memory map both processes have open."""

    def __init__(self, buffer: mmap.mmap, offset: int):
        self._buffer, self._offset = buffer, offset

    @property
    def value(self) -> int:
        return struct.unpack_from("q", self._buffer, self._offset)[0]

    @value.setter
    def value(self, v: int) -> None:
        struct.pack_into("q", self._buffer, self._offset, int(v))


def _mapped_progress(path: str) -> tuple[QueryProgress, mmap.mmap]:
    with open(path, "r+b") as f:
        buffer = mmap.mmap(f.fileno(), 16)
    return QueryProgress(_MappedCell(buffer, 0), _MappedCell(buffer, 8)), buffer


def _answer(planner, q: PlanQuery, progress: QueryProgress) -> PlanAnswer:
    t0 = time.perf_counter()
    result = planner.plan(q.start, q.goal, q.points, q.clearance, q.budget, q.seed, progress=progress)
    return PlanAnswer(q.number, result, time.perf_counter() - t0, time.monotonic(), progress.cancelled)


def _serve(factory, inbox, outbox, progress: QueryProgress) -> None:
    """The worker's loop: build the planner once, then answer queries until told to stop (None)."""
    planner = factory()
    outbox.put(("ready", None))
    while True:
        q = inbox.get()
        if q is None:
            return
        try:
            outbox.put(("answer", _answer(planner, q, progress)))
        except Exception as exc:            # a planner bug must reach the loop, not hang it
            outbox.put(("error", f"{type(exc).__name__}: {exc}"))


class _Pipe:
    """Pickled messages over one end of a pipe (a file descriptor)."""

    def __init__(self, conn: Connection):
        self.conn = conn

    def get(self):
        return self.conn.recv()

    def put(self, item) -> None:
        self.conn.send(item)


#: what a planning process runs (``python -c _CHILD INBOX OUTBOX PROGRESS``): this module imported under its
#: own name, so that what the process sends unpickles in the parent
_CHILD = "import sys; from lexstack.runtime.plan_worker import _worker_main; sys.exit(_worker_main(sys.argv[1:]))"


def _worker_main(argv: list[str]) -> int:
    """A planning process (:data:`_CHILD` ``INBOX OUTBOX PROGRESS``, file descriptors and a path): the parent
    sends its import path and the pickled factory first, then queries; the process ends when told to
    (None) or when the parent's end of the pipe closes (the parent died)."""
    inbox, outbox = Connection(int(argv[0]), writable=False), Connection(int(argv[1]), readable=False)
    progress, _buffer = _mapped_progress(argv[2])
    logging.getLogger("lexstack.runtime").setLevel(logging.ERROR)       # the loop logs what a query did
    try:
        sys.path[:] = pickle.loads(inbox.recv_bytes())        # so that the factory's modules import here
        factory = pickle.loads(inbox.recv_bytes())
        _serve(factory, _Pipe(inbox), _Pipe(outbox), progress)
    except (EOFError, OSError):
        pass
    return 0


class PlanWorker:
    """One planning worker (module docstring). ``factory()`` builds the planner inside the worker: an
    object with ``plan(start, goal, points, clearance, budget, seed, progress=) -> PlanResult``; for a
    process worker it must pickle."""

    def __init__(self, factory, kind: str = "process"):
        if kind not in WORKERS:
            raise PlanWorkerError(f"unknown planning worker '{kind}' (choose from {', '.join(WORKERS)})")
        self.kind = kind
        self._factory = factory
        self._started = False
        self.in_flight: PlanQuery | None = None
        self.submitted_wall = 0.0       # time.monotonic() when the query in flight was handed over
        self._ready: PlanAnswer | None = None
        self._draining, self._drain_since = False, 0.0      # an abandoned query not yet stopped
        self.restarts = 0

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the worker (a query also starts it); returns at once."""
        if self._started:
            return
        if self.kind == "process":
            # a plain interpreter importing this module, not multiprocessing: nothing of the user's main
            # script runs again in it
            with tempfile.NamedTemporaryFile(prefix="lexstack-plan-", dir=_shared_dir(), delete=False) as f:
                f.write(bytes(16))
                progress_path = f.name
            self.progress, self._buffer = _mapped_progress(progress_path)
            child_reads, parent_writes = os.pipe()
            parent_reads, child_writes = os.pipe()
            try:
                self._proc = subprocess.Popen(
                    [sys.executable, "-c", _CHILD, str(child_reads), str(child_writes), progress_path],
                    pass_fds=(child_reads, child_writes), stdin=subprocess.DEVNULL, close_fds=True)
            except OSError as exc:
                raise PlanWorkerError(f"cannot start the planning process: {exc}") from None
            finally:
                os.close(child_reads)
                os.close(child_writes)
            self._send = Connection(parent_writes, readable=False)
            self._conn = Connection(parent_reads, writable=False)
            self._progress_path = progress_path
            self._outgoing: queue.Queue = queue.Queue()
            self._sender = threading.Thread(target=self._hand_over, name="lexstack-planner-send", daemon=True,
                                            args=(self._outgoing, self._send))
            self._sender.start()
            try:
                self._send.send_bytes(pickle.dumps(sys.path))
                self._send.send_bytes(pickle.dumps(self._factory))
            except (OSError, pickle.PicklingError) as exc:
                self._kill()
                raise PlanWorkerError(f"cannot hand the planner to its process: {exc}") from None
        else:
            self.progress = QueryProgress.local()
            self._inbox, self._outbox = queue.Queue(), queue.Queue()
            self._thread = threading.Thread(target=_serve, name="lexstack-planner", daemon=True,
                                            args=(self._factory, self._inbox, self._outbox, self.progress))
            self._thread.start()
        self._started = True
        _LIVE.add(self)

    def close(self) -> None:
        """Stop the worker (an abandoned query in it is cancelled first)."""
        if not self._started:
            return
        self.progress.cancel()
        if self.kind == "process":
            self._outgoing.put(None)
            self._sender.join(WORKER_STOP_S)
            try:
                self._proc.wait(WORKER_STOP_S)
            except subprocess.TimeoutExpired:
                pass
            self._kill()
        else:
            self._inbox.put(None)
            self._thread.join(WORKER_STOP_S)        # a thread left in native code at exit can abort the process
        self._started = False
        self.in_flight, self._ready, self._draining = None, None, False
        _LIVE.discard(self)

    @staticmethod
    def _hand_over(outgoing: queue.Queue, send: Connection) -> None:
        """The sender thread: queries (and the final None) to the process, in order."""
        while True:
            q = outgoing.get()
            try:
                send.send(q)
            except OSError:
                return                  # the process is gone: the loop finds out from its end of the pipe
            if q is None:
                return

    def _kill(self) -> None:
        """End the process (by its PID) and free its pipes and progress map."""
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        for end in (self._send, self._conn):
            try:
                end.close()
            except OSError:
                pass
        try:
            os.unlink(self._progress_path)
        except OSError:
            pass

    def __del__(self):               # a dropped controller must not leave its worker behind
        try:
            self.close()
        except Exception:
            pass

    # -- queries ----------------------------------------------------------------------------------
    def submit(self, q: PlanQuery) -> None:
        if not self.free():
            raise PlanWorkerError("a query is already in flight: at most one at a time")
        self.start()
        self.progress.clear()
        self.in_flight, self._ready = q, None
        self.submitted_wall = time.monotonic()
        if self.kind == "process":
            # a query with thousands of sensed points fills the pipe: a thread hands it over, not the tick
            self._outgoing.put(q)
        else:
            self._inbox.put(q)

    def _receive(self, timeout: float) -> tuple | None:
        """The worker's next message, waiting up to ``timeout`` seconds; None when there is none."""
        if self.kind == "process":
            try:
                if not self._conn.poll(timeout):
                    if self._proc.poll() is not None:
                        raise PlanWorkerError(f"the planning process died (exit code {self._proc.returncode})")
                    return None
                return self._conn.recv()
            except (EOFError, OSError):
                raise PlanWorkerError(f"the planning process closed its pipe (exit code {self._proc.poll()})") from None
        try:
            return self._outbox.get(timeout=timeout) if timeout > 0 else self._outbox.get_nowait()
        except queue.Empty:
            return None

    def answer(self, timeout: float = 0.0) -> PlanAnswer | None:
        """The in-flight query's answer once the worker has given it (kept until :meth:`release`),
        waiting up to ``timeout`` seconds for it."""
        if self._ready is not None or self.in_flight is None:
            return self._ready
        deadline = time.monotonic() + timeout
        while True:
            msg = self._receive(max(0.0, deadline - time.monotonic()))
            if msg is None:
                return None
            kind, body = msg
            if kind == "ready":
                continue
            if kind == "error":
                self.in_flight = None
                raise PlanWorkerError(f"the planner failed: {body}")
            if body.number == self.in_flight.number:
                self._ready = body
                return body
            # an answer to an abandoned query that finished anyway: dropped

    def release(self) -> None:
        """The in-flight query is done with (its answer used or dropped): the worker is free."""
        self.in_flight, self._ready = None, None

    def abandon(self, wait: bool = True) -> None:
        """Stop the in-flight query: the worker is told to stop searching and is free again once it has.
        With ``wait`` this returns then (a simulated clock: the next query's start must not depend on
        the machine); without, at once, and :meth:`free` says when the worker can take the next query.
        A process that does not stop within WORKER_STOP_S is ended and started again."""
        if self.in_flight is None:
            return
        self.progress.cancel()
        self._draining, self._drain_since = True, time.monotonic()
        if wait:
            self.answer(WORKER_STOP_S)
            self.free()
            if self._draining:
                self._restart()

    def free(self) -> bool:
        """Whether the worker can take a query: nothing in flight, and an abandoned query has stopped
        (a process that has not stopped within WORKER_STOP_S is restarted)."""
        if not self._draining:
            return self.in_flight is None
        if self.answer() is not None:
            self._draining = False
            self.release()
        elif time.monotonic() - self._drain_since > WORKER_STOP_S:
            self._restart()
        return not self._draining

    def _restart(self) -> None:
        if self.kind == "process":
            log.warning("the planning process did not stop an abandoned query within %.1f s: restarting it",
                        WORKER_STOP_S)
            self._kill()
            self._started = False
            self.restarts += 1
            self.release()
            self._draining = False
            self.start()
        # a thread cannot be ended: it stays busy until its planner returns


class PlanClock:
    """When a query's answer is available, in the controller's time (module docstring)."""

    def __init__(self, mode: str = "arrival"):
        if mode not in CLOCKS:
            raise PlanWorkerError(f"unknown planning clock '{mode}' (choose from {', '.join(CLOCKS)})")
        self.mode = mode

    def latency(self, answer: PlanAnswer, worker: PlanWorker, elapsed: float) -> float:
        """The answer's latency [s]: its state checks at STATES_PER_SECOND (modelled), the wall time
        from its submission to its answer (measured), or the time elapsed when it arrived (arrival)."""
        if self.mode == "modelled":
            return answer.result.states_checked / STATES_PER_SECOND
        if self.mode == "measured":
            return max(0.0, answer.finished - worker.submitted_wall)
        return elapsed

    def accrued(self, worker: PlanWorker) -> float:
        """A lower bound of the in-flight query's latency so far [s]."""
        if self.mode == "modelled":
            return worker.progress.checks / STATES_PER_SECOND
        return time.monotonic() - worker.submitted_wall

    def available(self, answer: PlanAnswer | None, worker: PlanWorker, elapsed: float) -> bool:
        """Whether ``answer`` (None: not arrived) counts as there ``elapsed`` seconds after its query's tick."""
        return answer is not None and self.latency(answer, worker, elapsed) <= elapsed + LATENCY_TOL

    def settle(self, worker: PlanWorker, elapsed: float) -> None:
        """Wait until it is known whether the in-flight query's answer is available ``elapsed`` seconds
        after its tick: it has arrived, or its latency so far already passes ``elapsed`` by more than
        LATENCY_TOL (the same rule as :meth:`available`, so that the answer is never decided by when
        it happens to arrive). Never waits with the ``arrival`` clock."""
        if self.mode == "arrival" or worker.in_flight is None:
            return
        while worker.answer() is None and self.accrued(worker) <= elapsed + LATENCY_TOL:
            worker.answer(SETTLE_POLL_S)


#: the started workers, stopped when the interpreter exits
_LIVE: "weakref.WeakSet[PlanWorker]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for worker in list(_LIVE):
        worker.close()


def _shared_dir() -> str | None:
    """Where the progress map lives: memory (/dev/shm) when the machine has it."""
    return "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None

