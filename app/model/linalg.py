"""Small dense linear algebra for the compiled kernels, BLAS- and allocation-free (numba).

At 4 x 4 a call into BLAS/LAPACK or a fresh array costs more than the arithmetic; the `_into`
forms write into arrays the caller allocated once per integration.

The `_into` kernels of the RK4 stage (here, in app.model.planar, app.control.laws and
app.sim.closed_loop) are compiled with `_nrt=False`: without numba's runtime, no array of theirs
carries a reference count, so passing one costs nothing (with it, numba increments and decrements
an atomic count per array per call, ~300 calls a stage, and fails to prune them across calls:
1.5x the whole loop's time here, more on CPUs where atomics cost more). Their callers own every
array they touch. A kernel compiled so cannot allocate: an `np.empty`, an array expression or a
slice assignment in one fails at compile time ("NRT required but not enabled"), which keeps the
stage allocation-free by construction.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types

#: numba's private option that compiles a function without its runtime (reference counts, allocation).
_NO_RUNTIME: dict[str, Any] = {"_nrt": False}


def stage_kernel(inline: str = "never") -> Callable[[Callable[..., Any]], Any]:
    """The decorator of the RK4 stage's kernels: njit, cached, without numba's runtime (see above)."""
    return njit(cache=True, inline=inline, **_NO_RUNTIME)  # type: ignore[no-any-return, call-overload]


#: Array types of kernels compiled for one signature (`compile_only`): vectors and matrices of
#: their own, and any float64 vector of a caller's (a read-only, strided one converts to it).
VECTOR = types.Array(types.float64, 1, "C")
MATRIX = types.Array(types.float64, 2, "C")
ANY_VECTOR = types.Array(types.float64, 1, "A", readonly=True)


def compile_only(kernel: Any, signature: Any) -> None:
    """Compile kernel for this signature (from numba's cache if there) and for no other.

    A call then converts its arguments to the signature, e.g. any float64 vector to ANY_VECTOR,
    instead of compiling a new version for a read-only or strided array a student's code made.
    """
    if tuple(signature.args) not in kernel.overloads:  # once per process
        kernel.compile(signature)
        kernel.disable_compile()


@stage_kernel(inline="always")
def dot(a, b):  # type: ignore[no-untyped-def]
    """a . b for short vectors (numba's @ calls BLAS, far slower at this size)."""
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


@stage_kernel()
def put_into(out, at, src):  # type: ignore[no-untyped-def]
    """out[at:at + len(src)] = src (a slice assignment needs numba's runtime; this does not)."""
    for i in range(src.shape[0]):
        out[at + i] = src[i]


@stage_kernel()
def matvec_into(A, x, out):  # type: ignore[no-untyped-def]
    """out = A x for small dense A (no allocation)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@stage_kernel()
def rmatvec_into(A, x, out):  # type: ignore[no-untyped-def]
    """out = A^T x for small dense A (no allocation)."""
    for j in range(A.shape[1]):
        acc = 0.0
        for i in range(A.shape[0]):
            acc += A[i, j] * x[i]
        out[j] = acc


@stage_kernel()
def matmul_into(A, B, out):  # type: ignore[no-untyped-def]
    """out = A B for small dense matrices (no allocation; out must not be A or B)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            out[i, j] = 0.0
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]


@stage_kernel()
def matmul_tn_into(A, B, out):  # type: ignore[no-untyped-def]
    """out = A^T B for small dense matrices (no allocation; out must not be A or B)."""
    for i in range(A.shape[1]):
        for j in range(B.shape[1]):
            out[i, j] = 0.0
        for k in range(A.shape[0]):
            a = A[k, i]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]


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


@stage_kernel()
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


@stage_kernel()
def quadratic_form(M, x):  # type: ignore[no-untyped-def]
    """x^T M x as x . (M x)."""
    acc = 0.0
    for i in range(M.shape[0]):
        row = 0.0
        for j in range(M.shape[1]):
            row += M[i, j] * x[j]
        acc += x[i] * row
    return acc
