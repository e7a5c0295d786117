"""Arithmetic whose results do not depend on the CPU (docs/architecture.md, "Portability").

numpy hands some operations to code chosen at run time for the processor: matrix products,
solves, determinants and eigenvalues go to an OpenBLAS/LAPACK kernel picked per CPU
(SkylakeX on an AVX-512 Intel, Haswell on an AMD EPYC), and on AVX-512 machines
``np.power``, ``np.arctan2``, ``np.tan``, ``np.exp`` and ``np.log`` of float64 arrays run
vectorised implementations of their own. Each choice rounds differently in the last bits, and
a detection range is a threshold: a last-bit change of r* can move a decision by a sensor tick.
So the model's own numbers (r*, plans, estimates) use the functions below instead. Each is a
fixed sequence of IEEE additions, multiplications, divisions and square roots, which every
x86-64 rounds alike, or numpy's ``einsum`` (compiled once for numpy's baseline, never handed to
BLAS without ``optimize``), or the C library's scalar functions.

``tests/test_portability.py`` runs the golden tests again under a second OpenBLAS kernel and
with numpy's AVX2 paths switched off, and they must give the same bits.
"""

from __future__ import annotations

import math

import numpy as np

_UFUNCS = {name: np.frompyfunc(getattr(math, name), nargs, 1)
           for name, nargs in (("atan2", 2), ("tan", 1), ("exp", 1), ("log", 1), ("pow", 2))}


def dot(a, b) -> np.ndarray:
    """Sum over the last axis of ``a * b`` (batched dot products)."""
    return np.einsum("...i,...i->...", np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def matvec(m, x) -> np.ndarray:
    """``m @ x`` for ``m (..., i, j)`` and ``x (..., j)``."""
    return np.einsum("...ij,...j->...i", np.asarray(m, dtype=float), np.asarray(x, dtype=float))


def matmul(a, b) -> np.ndarray:
    """``a @ b`` for ``a (..., i, j)`` and ``b (..., j, k)``."""
    return np.einsum("...ij,...jk->...ik", np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def ipow(x, k: int) -> np.ndarray:
    """``x ** k`` for an integer ``k`` (negative: the reciprocal), by repeated multiplication."""
    x = np.asarray(x, dtype=float)
    out = np.ones_like(x)
    for _ in range(abs(int(k))):
        out = out * x
    return 1.0 / out if k < 0 else out


def powers(x, n: int) -> np.ndarray:
    """``(..., n)``: x^0, x^1, ..., x^(n-1), each the previous times x (x^0 = 1, x^1 = x exactly)."""
    x = np.asarray(x, dtype=float)
    out = np.empty(x.shape + (n,))
    if n:
        out[..., 0] = 1.0
    for i in range(1, n):
        out[..., i] = x if i == 1 else out[..., i - 1] * x
    return out


def norm(v) -> np.ndarray:
    """Euclidean norm over the last axis."""
    v = np.asarray(v, dtype=float)
    return np.sqrt(dot(v, v))


def _scalar(name: str, *args) -> np.ndarray:
    out = _UFUNCS[name](*(np.asarray(a, dtype=float) for a in args))
    return np.asarray(out, dtype=float) if isinstance(out, np.ndarray) else np.float64(out)


def arctan2(y, x) -> np.ndarray:
    """``atan2`` elementwise, by the C library's scalar function."""
    return _scalar("atan2", y, x)


def tan(x) -> np.ndarray:
    """``tan`` elementwise, by the C library's scalar function."""
    return _scalar("tan", x)


def exp(x) -> np.ndarray:
    """``exp`` elementwise, by the C library's scalar function."""
    return _scalar("exp", x)


def log(x) -> np.ndarray:
    """``log`` elementwise, by the C library's scalar function (x > 0)."""
    return _scalar("log", x)


def power(x, y) -> np.ndarray:
    """``x ** y`` elementwise for real exponents, by the C library's scalar ``pow``."""
    return _scalar("pow", x, y)


def det3(a) -> np.ndarray:
    """Determinants of ``(..., 3, 3)`` matrices by the cofactor expansion along the first row."""
    a = np.asarray(a, dtype=float)
    return (a[..., 0, 0] * (a[..., 1, 1] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 1])
            - a[..., 0, 1] * (a[..., 1, 0] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 0])
            + a[..., 0, 2] * (a[..., 1, 0] * a[..., 2, 1] - a[..., 1, 1] * a[..., 2, 0]))


def solve_spd(a, b) -> np.ndarray:
    """Solve ``a x = b`` for symmetric positive-definite ``a (..., n, n)``.

    Gaussian elimination without pivoting (stable for such matrices), batched: ``b`` is
    ``(..., n)`` or ``(..., n, k)``.
    """
    a = np.array(a, dtype=float)
    b = np.array(b, dtype=float)
    vector = b.ndim == a.ndim - 1
    if vector:
        b = b[..., None]
    n = a.shape[-1]
    for k in range(n - 1):
        f = a[..., k + 1:, k] / a[..., k, k, None]  # (..., n-k-1)
        a[..., k + 1:, k + 1:] -= f[..., :, None] * a[..., k, None, k + 1:]
        b[..., k + 1:, :] -= f[..., :, None] * b[..., k, None, :]
    x = np.empty_like(b)
    for k in range(n - 1, -1, -1):
        acc = b[..., k, :]
        if k + 1 < n:
            acc = acc - np.einsum("...j,...jm->...m", a[..., k, k + 1:], x[..., k + 1:, :])
        x[..., k, :] = acc / a[..., k, k, None]
    return x[..., 0] if vector else x


def solve_small(a, b) -> np.ndarray:
    """Solve ``a x = b`` for one small square matrix ``a (n, n)`` (Gauss-Jordan, partial pivoting).

    ``b`` is ``(n,)`` or ``(n, k)``. For matrices that are not positive definite (the rotor
    mixer); plain Python floats, so it is for set-up, not for hot paths.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    vector = b.ndim == 1
    rhs = b[:, None] if vector else b
    n = a.shape[0]
    aug = [[float(x) for x in a[r]] + [float(x) for x in rhs[r]] for r in range(n)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(aug[r][col]))
        if aug[piv][col] == 0.0:
            raise ValueError("solve_small: the matrix is singular")
        aug[col], aug[piv] = aug[piv], aug[col]
        pv = aug[col][col]
        aug[col] = [x / pv for x in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0.0:
                f = aug[r][col]
                aug[r] = [x - f * y for x, y in zip(aug[r], aug[col], strict=True)]
    x = np.array([row[n:] for row in aug])
    return x[:, 0] if vector else x


__all__ = ["arctan2", "det3", "dot", "exp", "ipow", "log", "matmul", "matvec", "norm", "power", "powers",
           "solve_small", "solve_spd", "tan"]
