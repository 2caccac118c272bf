"""The order in which UAS yield: a total order both sides of every pair compute alike.

A UAS keeps clear of every neighbour of higher :func:`rank` (their look-aheads are fixed
obstacles to it) and is kept clear of by every one of lower rank. The rank is the
configured priority first; among equal priorities a hash of the id decides, then the id.
The hash scatters the order around a symmetric formation: on an exactly symmetric circle
with one priority, neighbours in id order would yield in a rotating pattern that every
UAS meets the same way; a scattered order gives each crossing a clear leader.
"""

from __future__ import annotations

_MASK = 0xFFFFFFFFFFFFFFFF


def id_hash(uas_id: int) -> int:
    """A 64-bit mix of ``uas_id`` (splitmix64's finaliser): deterministic on every host."""
    z = (int(uas_id) * 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def rank(priority: int, uas_id: int) -> tuple[int, int, int]:
    """Sort key of a UAS: ``(priority, id_hash(uas_id), uas_id)``; larger goes first."""
    return (int(priority), id_hash(uas_id), int(uas_id))


def outranks(priority: int, uas_id: int, peer_priority: int, peer_id: int) -> bool:
    """True if the peer keeps clear of this UAS (this UAS ranks higher).

    Raises ValueError for the same id on both sides: a UAS has no rank against itself.
    """
    if int(uas_id) == int(peer_id):
        raise ValueError(f"peer_id must differ from uas_id, got {peer_id!r} for both")
    return rank(priority, uas_id) > rank(peer_priority, peer_id)
