"""Group commit: concurrent requests share one round of blocking work.

`Batcher.submit(item)` queues `item` and waits for its result. While fewer than `concurrency`
batches are running, a submission starts one at once with everything pending (nothing is added
when idle); otherwise new submissions wait and form the next batch, taken by the first batch
thread to be free. Under load the batches grow by themselves, so one database commit and one
Redis round trip serve many requests.

`process(items)` runs in that thread and returns one result per item, in order: a value, or an
exception that is raised to that item's caller only. If `process` itself raises, every item of
the batch gets `error_for(exc)` (a fresh exception each) and the error is logged.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Generic, TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


class Batcher(Generic[T, R]):
    def __init__(
        self,
        name: str,
        process: Callable[[list[T]], Sequence[R | BaseException]],
        error_for: Callable[[BaseException], BaseException],
        *,
        max_batch: int = 256,
        concurrency: int = 1,
    ) -> None:
        self.name = name
        self.process = process
        self.error_for = error_for
        self.max_batch = max_batch
        self.concurrency = concurrency
        self._executor = ThreadPoolExecutor(
            max_workers=concurrency, thread_name_prefix=f"batch-{name}"
        )
        self._pending: list[tuple[T, asyncio.Future[R]]] = []
        self._tasks: set[asyncio.Task[None]] = set()
        self._closed = False
        #: batches run and items processed (for tests and diagnostics)
        self.batches = 0
        self.items = 0

    async def submit(self, item: T) -> R:
        if self._closed:
            raise RuntimeError(f"batcher {self.name} is closed")
        loop = asyncio.get_running_loop()
        future: asyncio.Future[R] = loop.create_future()
        self._pending.append((item, future))
        if len(self._tasks) < self.concurrency:
            task = loop.create_task(self._drain(), name=f"batch-{self.name}")
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
        # If this request is cancelled (the client went away), so is its future; the batch
        # still does its work and then skips the answer.
        return await future

    async def _drain(self) -> None:
        loop = asyncio.get_running_loop()
        batch: list[tuple[T, asyncio.Future[R]]] = []
        try:
            while self._pending:
                batch = self._pending[: self.max_batch]
                del self._pending[: self.max_batch]
                items = [item for item, _ in batch]
                try:
                    results: Sequence[R | BaseException] = await loop.run_in_executor(
                        self._executor, self.process, items
                    )
                    if len(results) != len(items):
                        raise RuntimeError(f"{len(results)} results for {len(items)} items")
                except Exception as exc:
                    log.exception("batch %s of %d items failed", self.name, len(items))
                    results = [self.error_for(exc) for _ in items]
                self.batches += 1
                self.items += len(items)
                for (_, future), result in zip(batch, results, strict=True):
                    if future.done():
                        continue
                    if isinstance(result, BaseException):
                        future.set_exception(result)
                    else:
                        future.set_result(result)
                batch = []
        finally:
            # Cancelled mid-batch (the loop is shutting down): nobody is left to answer.
            for _, future in batch:
                if not future.done():
                    future.set_exception(self.error_for(RuntimeError("shutting down")))
            me = asyncio.current_task()
            if me is not None:  # now, not in a done callback: a submit may come first
                self._tasks.discard(me)
            if not self._tasks:  # the last drain: fail what nobody will take
                for _, future in self._pending:
                    if not future.done():
                        future.set_exception(self.error_for(RuntimeError("shutting down")))
                self._pending.clear()

    async def aclose(self) -> None:
        """Finish what is pending, then refuse new submissions."""
        self._closed = True
        while self._tasks:
            await asyncio.shield(next(iter(self._tasks)))

    def shutdown(self) -> None:
        self._closed = True
        self._executor.shutdown(wait=True)
        if self.batches:
            log.info(
                "batcher %s: %d items in %d batches (%.1f a batch)",
                self.name,
                self.items,
                self.batches,
                self.items / self.batches,
            )
