"""A sink in a thread of its own (:class:`ThreadedSink`), in a module of its own: ``analyze`` runs its summary
through it without importing the solver (0.1-0.2 s of its start, measured)."""
from __future__ import annotations


class ThreadedSink:
    """Runs another sink's ``write`` in a thread of its own, so that it overlaps the solver (whose
    kernels release the GIL, as do numpy's FFTs and copies and zstd): blocks are handed over through a
    queue of at most ``depth`` blocks (memory stays bounded); the blocks reach the sink in order.  An
    error in the sink is raised in the caller's thread at the next :meth:`write` or at :meth:`close`."""

    def __init__(self, sink, depth: int = 1, name: str = "sink"):
        import queue
        import threading

        self.sink = sink
        self._q: "queue.Queue" = queue.Queue(maxsize=max(1, int(depth)))
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name=f"wt-{name}", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            blk = self._q.get()
            if blk is None:
                return
            if self._error is None:
                try:
                    self.sink.write(blk)
                except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                    self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    def write(self, block) -> None:
        self._raise()
        self._q.put(block)

    def _join(self) -> None:
        if self._thread.is_alive():
            self._q.put(None)
            self._thread.join()

    def close(self) -> None:
        self._join()
        self._raise()
        self.sink.close()

    def abort(self) -> None:
        self._join()
        self._error = None
        getattr(self.sink, "abort", self.sink.close)()

    def __getattr__(self, name):
        return getattr(self.sink, name)
