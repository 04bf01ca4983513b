"""numba typed lists built and filled in cached compiled code.

A :class:`numba.typed.List` made and filled from Python compiles its methods for the item
type in every new process (several seconds for a few item types); the same operations
inside ``cache=True`` functions are compiled once into the disk cache. The lists these
functions return are ordinary typed lists, passed to kernels as they are.
"""

from __future__ import annotations

from collections.abc import Sequence

from numba import njit
from numba.typed import List

__all__ = ["list_of", "list_put", "put_items"]


@njit(cache=True)
def list_of(item):
    """A typed list holding ``item``."""
    items = List()
    items.append(item)
    return items


@njit(cache=True)
def list_put(items, k, item):
    """``items[k] = item``, or append it when ``k == len(items)``."""
    if k < len(items):
        items[k] = item
    else:
        items.append(item)


def put_items(lists: list, k: int, entries: Sequence, held: Sequence | None = None) -> None:
    """Entry i of ``entries`` as item k of typed list i of ``lists`` (a None: made now),
    unless it is ``held[i]``, the item k put there before."""
    for i, entry in enumerate(entries):
        if held is not None and held[i] is entry:
            continue
        if lists[i] is None:
            lists[i] = list_of(entry)
        else:
            list_put(lists[i], k, entry)
