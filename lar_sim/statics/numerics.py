"""Small numerical tools shared by the statics: a damped Newton-Raphson solver."""

from __future__ import annotations

import numpy as np


class NewtonFailure(RuntimeError):
    pass


def newton(fun_jac, x0, tol: float, max_iter: int = 50, max_halvings: int = 30):
    """Newton-Raphson (Press et al., Numerical Recipes, cited by the thesis as [27]) with
    backtracking on the residual norm.

    ``fun_jac(x) -> (r, J)``; stops when max|r| <= tol. Returns (x, r, iterations).
    """
    x = np.array(x0, dtype=float)
    r, J = fun_jac(x)
    norm = np.max(np.abs(r))
    for it in range(1, max_iter + 1):
        if norm <= tol:
            return x, r, it - 1
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError as exc:
            raise NewtonFailure(f"singular Jacobian: {exc}") from None
        step = 1.0
        for _ in range(max_halvings):
            x_new = x + step * dx
            r_new, J_new = fun_jac(x_new)
            norm_new = np.max(np.abs(r_new))
            if np.isfinite(norm_new) and norm_new < norm:
                break
            step *= 0.5
        else:
            raise NewtonFailure(f"no descent after {max_halvings} halvings (|r| = {norm:.3g})")
        x, r, J, norm = x_new, r_new, J_new, norm_new
    if norm <= tol:
        return x, r, max_iter
    raise NewtonFailure(f"no convergence in {max_iter} iterations (|r| = {norm:.3g})")
