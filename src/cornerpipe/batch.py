"""The batch engine: one function over many arguments, on all cores or on a Dask cluster,
results in the order of the arguments, with a bounded number of them in flight.

:func:`ordered_map` is all there is. The command line runs its detections through it, and so
can anything else that maps a picklable function over a long, lazy sequence (the synthesis
sweeps): it never reads more of the arguments than ``window`` ahead of the result it yields,
so memory stays that of ``window`` calls however long the sequence is.

Locally the calls run on threads: the CPU kernel and Pillow's decoders release the GIL, and
threads need no pickling of images or results. With ``scheduler`` (a Dask scheduler's
address, e.g. ``tcp://10.0.0.5:8786``) they run on that cluster's workers through
``dask.distributed.Client.submit``, which must be able to import ``function`` and read the
files it is given.
"""

import os
import queue
import threading
from collections import deque
from concurrent.futures import Executor, Future

from .extras import need

__all__ = ["ordered_map", "connect", "default_jobs", "SchedulerUnreachable"]


class SchedulerUnreachable(ConnectionError):
    """No Dask scheduler to be reached at ``address``: not an address, an unknown host, or
    nothing answering there; ``reason`` says which."""

    def __init__(self, address, reason):
        super().__init__(f"scheduler {address!r}: {reason}")
        self.address, self.reason = address, reason


def default_jobs():
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # not on Linux
        return os.cpu_count() or 1


def _check_jobs(jobs):
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, not {jobs!r}")


def ordered_map(function, arguments, *, jobs=None, scheduler=None, window=None, stop=None):
    """Yield ``function(argument)`` for each of ``arguments``, in their order.

    Parameters
    ----------
    function : callable
        Called once per argument; an exception it raises ends the map (the calls already
        started finish first, the others are cancelled) and comes out of this generator.
    arguments : iterable
        Read lazily, at most ``window`` items ahead of the result last yielded.
    jobs : int, optional
        Threads to run on locally (default: every CPU; 1 runs each call in the caller's
        thread, unless ``stop`` is given). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        The address of a Dask distributed scheduler to run the calls on instead, or a Client
        of one (:func:`connect`; left open). An address that is not one, names an unknown host
        or has no scheduler answering (within Dask's connect timeout) raises
        :class:`SchedulerUnreachable` (a ConnectionError).
    window : int, optional
        Calls in flight at most (default: twice the threads, locally or on the cluster).
    stop : threading.Event, optional
        Once it is set, the map ends within :data:`STOP_LATENCY` seconds, whatever the calls
        in flight are doing: those not started are cancelled, the running ones are left to
        end on their own (daemon threads, or the cluster's workers), their results dropped.

    Closing the generator early (``break``, an exception in the consumer) cancels the calls
    not started and waits for the running ones, so no work outlives it.

    Examples
    --------
    >>> from cornerpipe.batch import ordered_map
    >>> list(ordered_map(abs, [-3, 1, -2], jobs=2))
    [3, 1, 2]
    """
    if scheduler is not None:
        yield from _on_cluster(function, arguments, scheduler, window, stop)
        return
    jobs = default_jobs() if jobs is None else jobs
    _check_jobs(jobs)
    if jobs == 1 and stop is None:
        for argument in arguments:
            yield function(argument)
        return
    pool = _Threads(jobs)
    try:
        yield from _windowed(pool.submit, function, arguments,
                             2 * jobs if window is None else window,
                             cancel=lambda future: future.cancel(), stop=stop)
    finally:
        pool.shutdown(wait=stop is None or not stop.is_set())


#: How long a set ``stop`` of :func:`ordered_map` may go unnoticed, in seconds.
STOP_LATENCY = 0.05


class _Threads(Executor):
    """``jobs`` daemon threads that run the calls submitted: a stopped map leaves the running
    calls behind, which a ThreadPoolExecutor would not let the process do (its threads are
    joined at exit, so the process would wait for them to end)."""

    def __init__(self, jobs):
        self._calls = queue.SimpleQueue()
        self._threads = [threading.Thread(target=self._work, daemon=True,
                                          name=f"cornerpipe-batch-{index}")
                         for index in range(jobs)]
        for thread in self._threads:
            thread.start()

    def submit(self, function, argument):
        future = Future()
        self._calls.put((future, function, argument))
        return future

    def _work(self):
        while (call := self._calls.get()) is not None:
            future, function, argument = call
            if future.set_running_or_notify_cancel():
                try:
                    future.set_result(function(argument))
                except BaseException as error:   # the caller's, as an executor's would be
                    future.set_exception(error)

    def shutdown(self, wait=True, *, cancel_futures=False):
        for _ in self._threads:
            self._calls.put(None)
        if wait:
            for thread in self._threads:
                thread.join()


def _result(future, stop):
    """``future``'s result, or ``_STOPPED`` once ``stop`` is set (at once if it is)."""
    if stop is None:
        return future.result()
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    while not stop.is_set():
        if done.wait(STOP_LATENCY):
            return future.result()
    return _STOPPED


_STOPPED = object()


def _windowed(submit, function, arguments, window, cancel, stop=None):
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window must be a positive integer, not {window!r}")
    pending = deque()
    try:
        for argument in arguments:
            if stop is not None and stop.is_set():
                return
            pending.append(submit(function, argument))
            if len(pending) >= window:
                if (result := _result(pending.popleft(), stop)) is _STOPPED:
                    return
                yield result
        while pending:
            if (result := _result(pending.popleft(), stop)) is _STOPPED:
                return
            yield result
    finally:
        for future in pending:
            cancel(future)


def connect(scheduler):
    """A ``dask.distributed.Client`` of the scheduler at the address ``scheduler``, for
    :func:`ordered_map` (use it as a context manager, which closes it); raises
    :class:`SchedulerUnreachable` when there is none to be reached."""
    need("cluster")
    from distributed import Client
    from distributed.comm import resolve_address
    try:
        # The address is checked first: a Client given one it cannot parse raises, then
        # spends a minute failing to close itself.
        resolve_address(scheduler)
        return Client(scheduler, set_as_default=False)
    except (OSError, ValueError) as problem:   # not an address, an unknown host, no scheduler
        raise SchedulerUnreachable(scheduler, getattr(problem, "strerror", None) or str(problem)
                                   ) from None


def _on_cluster(function, arguments, scheduler, window, stop):
    if isinstance(scheduler, str):
        with connect(scheduler) as client:
            yield from _on_cluster(function, arguments, client, window, stop)
        return
    client = scheduler
    threads = sum(client.nthreads().values()) or 1
    yield from _windowed(
        lambda function, argument: client.submit(function, argument, pure=False),
        function, arguments, 2 * threads if window is None else window,
        cancel=lambda future: future.cancel(), stop=stop)
