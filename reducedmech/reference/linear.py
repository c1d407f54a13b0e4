"""Dense linear solves in mpmath: Gaussian elimination with scaled partial pivoting."""

from mpmath import mpf

from .errors import SingularSystemError

__all__ = ["dense", "solve_linear"]


def solve_linear(A, b, what, rel_tol):
    """Solve ``A x = b`` (lists of mpf) by Gaussian elimination with scaled partial pivoting.

    Raises SingularSystemError when a pivot is below ``rel_tol`` times the row scale.
    """
    n = len(A)
    A = [list(row) + [b[i]] for i, row in enumerate(A)]
    scale = [max(abs(x) for x in row[:n]) for row in A]
    for i, s in enumerate(scale):
        if s == 0:
            raise SingularSystemError(f"{what}: row {i} is zero")
    for j in range(n):
        best, p = mpf(0), None
        for i in range(j, n):
            v = abs(A[i][j]) / scale[i]
            if v > best:
                best, p = v, i
        if p is None or best <= rel_tol:
            raise SingularSystemError(f"{what}: numerically singular (column {j})")
        if p != j:
            A[j], A[p] = A[p], A[j]
            scale[j], scale[p] = scale[p], scale[j]
        rowj, piv = A[j], A[j][j]
        nz = [k for k in range(j + 1, n + 1) if rowj[k] != 0]
        for i in range(j + 1, n):
            rowi = A[i]
            if rowi[j] == 0:
                continue
            f = rowi[j] / piv
            for k in nz:
                rowi[k] -= f * rowj[k]
            rowi[j] = mpf(0)
    x = [mpf(0)] * n
    for i in range(n - 1, -1, -1):
        s = A[i][n]
        for k in range(i + 1, n):
            if A[i][k] != 0:
                s -= A[i][k] * x[k]
        x[i] = s / A[i][i]
    return x


def dense(rows, ncols):
    A = []
    for _val, jac, _g in rows:
        r = [mpf(0)] * ncols
        for col, coef in jac.items():
            r[col] += coef
        A.append(r)
    return A

