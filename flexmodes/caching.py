"""One memoisation for the solvers' pure functions of frozen inputs.

Several fixed costs of a solve are pure functions of the (frozen, hashable) model inputs: fem's
element matrices of a link and the comparison mesh of its error estimate, exudyn's second mesh,
the exact solver's posture-free chain plan. A repeated solve, the postures of a map, or the
same arm in several studies answer them from a bounded cache. The cached results are read-only
arrays (the functions make them so), so the cache holds no state a caller could change.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["pure_cache"]

F = TypeVar("F", bound=Callable[..., Any])


def pure_cache(maxsize: int) -> Callable[[F], F]:
    """Memoise a pure function on its positional arguments, keeping at most ``maxsize`` results.

    Arguments that cannot be hashed (a subclass of the model's types with a mutable field) are
    not cached: the call is answered by the function itself. The undecorated function stays
    reachable as ``.uncached`` (for tests that compare the two).

    Examples
    --------
    >>> from flexmodes.caching import pure_cache
    >>> @pure_cache(maxsize=4)
    ... def square(x):
    ...     return x * x
    >>> square(3), square([2][0]), square.uncached(5)
    (9, 4, 25)
    """

    def decorate(fn: F) -> F:
        cached = functools.lru_cache(maxsize=maxsize)(fn)

        @functools.wraps(fn)
        def call(*args: Any) -> Any:
            try:
                return cached(*args)
            except TypeError:  # an unhashable argument: not cached
                return fn(*args)

        call.uncached = fn  # type: ignore[attr-defined]
        call.cache_clear = cached.cache_clear  # type: ignore[attr-defined]
        return call  # type: ignore[return-value]

    return decorate
