"""One lifecycle for everything that holds a resource: ``close()`` releases it once and is safe to call
again, ``closed`` says whether it was, use after close raises, and ``with`` closes on the way out.

A class derives from :class:`Closeable` and puts its release in ``_close()``; a method that needs the
resource calls ``self._check_open("name")`` first. (python-can's ``BusABC.shutdown`` and Gymnasium's
order-enforcing wrapper are the models: the base owns the bookkeeping, the backend one hook.)
"""

from __future__ import annotations

from typing import Self

from opencsi.errors import LifecycleError

__all__ = ["Closeable"]


class Closeable:
    """Open/closed bookkeeping: ``close()`` runs :meth:`_close` once; a context manager."""

    _closed: bool = False

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise LifecycleError(f"{type(self).__name__}.{what}() called after close()")

    def close(self) -> None:
        """Release the resource. Safe to call twice; the second call does nothing."""
        if self._closed:
            return
        try:
            self._close()
        finally:
            self._closed = True

    def _close(self) -> None:  # pragma: no cover - default does nothing
        """Hook: release the resource (called once)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
