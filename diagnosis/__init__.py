"""Observer-based fault diagnosis of switched linear systems.

Consumes state-space models per mode (``bondgraph.StateSpaceModel`` or plain
``(A, B, C, D)`` tuples) and measured data; never reads bond graphs itself.
"""
from __future__ import annotations

__all__: list[str] = []
