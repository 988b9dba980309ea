"""Small dense linear algebra for the compiled kernels, BLAS- and allocation-free (numba).

At 4 x 4 a call into BLAS/LAPACK or a fresh array costs more than the arithmetic; the `_into`
forms write into arrays the caller allocated once per integration.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@njit(cache=True, inline="always")
def dot(a, b):  # type: ignore[no-untyped-def]
    """a . b for short vectors (numba's @ calls BLAS, far slower at this size)."""
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


@njit(cache=True)
def matvec_into(A, x, out):  # type: ignore[no-untyped-def]
    """out = A x for small dense A (no allocation)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@njit(cache=True)
def rmatvec_into(A, x, out):  # type: ignore[no-untyped-def]
    """out = A^T x for small dense A (no allocation)."""
    for j in range(A.shape[1]):
        acc = 0.0
        for i in range(A.shape[0]):
            acc += A[i, j] * x[i]
        out[j] = acc


@njit(cache=True)
def matvec(A, x):  # type: ignore[no-untyped-def]
    """A x for small dense A."""
    out = np.empty(A.shape[0])
    matvec_into(A, x, out)
    return out


@njit(cache=True)
def rmatvec(A, x):  # type: ignore[no-untyped-def]
    """A^T x for small dense A."""
    out = np.empty(A.shape[1])
    rmatvec_into(A, x, out)
    return out


@njit(cache=True)
def solve_spd_into(M, b, L, x):  # type: ignore[no-untyped-def]
    """x with M x = b for a small SPD M (Cholesky into scratch L, no LAPACK call); x may be b."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = M[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = np.sqrt(acc) if i == j else acc / L[j, j]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]


@njit(cache=True)
def solve_spd(M, b):  # type: ignore[no-untyped-def]
    """x with M x = b for a small symmetric positive definite M."""
    x = np.empty(M.shape[0])
    solve_spd_into(M, b, np.empty_like(M), x)
    return x


@njit(cache=True)
def quadratic_form(M, x):  # type: ignore[no-untyped-def]
    """x^T M x as x . (M x)."""
    acc = 0.0
    for i in range(M.shape[0]):
        row = 0.0
        for j in range(M.shape[1]):
            row += M[i, j] * x[j]
        acc += x[i] * row
    return acc


def _strip_meminfo(context, builder, typ, value):  # type: ignore[no-untyped-def]
    """value with every array inside (tuples recursively) pointing at no meminfo."""
    if isinstance(typ, types.Array):
        ary = context.make_array(typ)(context, builder, value=value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(typ, types.BaseTuple):
        for i, member in enumerate(typ.types):  # type: ignore[attr-defined]  # every numba tuple has .types
            stripped = _strip_meminfo(context, builder, member, builder.extract_value(value, i))
            value = builder.insert_value(value, stripped, i)
    return value


def _borrowed(typingctx, x):  # type: ignore[no-untyped-def]
    """x (an array or a tuple of them) as views that carry no reference count.

    numba keeps an atomic reference count per array and, in code with loops and calls, fails to
    prune the increments: with every scratch array passed by reference they cost ~80% of a stage.
    A borrowed view costs nothing to pass. It is valid only while its owner x is alive, so borrow
    only a function's arguments (its caller holds them for the whole call; numba frees a local
    right after its last use), and never return or store a borrowed view.
    """

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return _strip_meminfo(context, builder, signature.args[0], args[0])

    return x(x), codegen


borrowed: Callable[[Any], Any] = intrinsic(_borrowed)  # type: ignore[assignment]  # called from numba only
