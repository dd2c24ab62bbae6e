"""Interleaved columns of CasADi expressions, for modules that write vector functions.

A plant or controller of ``n`` like parts (the swarm's robots) keeps their values interleaved
in one column, ``[a_1, b_1, ..., a_2, b_2, ...]``, as the engine lays states and MVs out; a
vector function (one MX operation on ``n`` numbers instead of ``n`` scalar ones) wants the
parts ``a``, ``b``, ... as columns of their own. These helpers go between the two.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca

__all__ = ["column", "interleave", "split"]


def column(v: Any) -> Any:
    """``v`` (a CasADi column, or a sequence of scalars as the engine passes them) as one
    column."""
    return ca.vertcat(*v) if isinstance(v, list | tuple) else v


def split(v: Any, k: int) -> list[Any]:
    """The ``k`` interleaved parts of a column ``[a_1, b_1, ..., a_2, b_2, ...]``."""
    m = v.numel() // k
    return [v[ca.Slice(j, k * m, k)] for j in range(k)]


def interleave(*cols: Sequence[Any]) -> Any:
    """``[a_1, b_1, ..., a_2, b_2, ...]`` from the columns ``a, b, ...`` (`split`'s inverse)."""
    return ca.vec(ca.transpose(ca.horzcat(*cols)))
