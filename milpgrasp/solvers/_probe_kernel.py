"""Compiled descent of ``phi`` on the sphere for the loop's cheap looks (numba, ``cache=True``).

:func:`descend` runs, start by start, the descent of :func:`milpgrasp.solvers._probe.descend`
(the NumPy reference, vectorised over the starts): a step along the geodesic against the
tangential gradient, the step grown by 1.5 (at most 0.5 rad) on success and shrunk by 0.3 on
failure, the same closed-form value and gradient (:meth:`._probe.SetModel.phi_grad`). Each
start is independent of the others in both, so the two visit the same points up to rounding.
The values the looks report are recomputed by the model's own support function
(:func:`._probe.violated_directions`), so rounding here can only change which direction is
found, never make a returned row invalid.
"""

import numpy as np

from .._jit import njit


@njit(cache=True)
def _contact(y, flat, base, width, cone, scales, zero, grad, add, proj):
    """One contact's support ``h(y)`` (at least 0); with `add` and ``h > 0`` its gradient (the
    attaining generator, or ``G_0 + G_c s^2 G_c^T y / ||s G_c^T y||``) is added to `grad`.
    `proj` (width,) is scratch space."""
    dim = y.shape[0]
    for c in range(width):
        p = 0.0
        for d in range(dim):
            p += y[d] * flat[d, base + c]
        proj[c] = p
    if not cone:
        h = proj[0]
        arg = 0
        for c in range(1, width):
            if proj[c] > h:
                h = proj[c]
                arg = c
        if not h > 0.0:
            return 0.0
        if add:
            for d in range(dim):
                grad[d] += flat[d, base + arg]
        return h
    norm2 = 0.0
    for c in range(1, width):
        t = proj[c] * scales[c - 1]
        norm2 += t * t
    norm = np.sqrt(norm2)
    h = proj[0] + norm
    if not h > 0.0:
        return 0.0
    if add:
        for d in range(dim):
            grad[d] += flat[d, base]
        if norm > zero:
            for c in range(1, width):
                coef = proj[c] * scales[c - 1] * scales[c - 1] / norm
                for d in range(dim):
                    grad[d] += coef * flat[d, base + c]
    return h


@njit(cache=True)
def _phi_grad(y, flat, k, width, cone, scales, q1, center, zero, grad, proj):
    """``phi(y)``, and its gradient into `grad`: `flat` (dim, k * width) holds the generators of
    each contact (polytopes: `width` of them, the attaining one counts) or its cone's columns
    (cones: the normal column, then the tangential ones scaled by `scales`); Q∞ sums the
    contacts, Q1 takes the largest (the first of equals). `proj` (width,) is scratch space."""
    dim = y.shape[0]
    for d in range(dim):
        grad[d] = 0.0
    value = 0.0
    if q1:
        best_i = -1
        for i in range(k):
            h = _contact(y, flat, i * width, width, cone, scales, zero, grad, False, proj)
            if h > value:
                value = h
                best_i = i
        if best_i >= 0:
            _contact(y, flat, best_i * width, width, cone, scales, zero, grad, True, proj)
    else:
        for i in range(k):
            value += _contact(y, flat, i * width, width, cone, scales, zero, grad, True, proj)
    for d in range(dim):
        value -= y[d] * center[d]
        grad[d] -= center[d]
    return value


@njit(cache=True, nogil=True)  # (the starts in two halves on two threads: _probe._descend_compiled)
def descend(starts, flat, k, width, cone, scales, q1, center, steps, first_step, zero, out_dirs, out_values):
    """Local minima of ``phi`` from each row of `starts` (n, dim) into `out_dirs`, `out_values`."""
    n, dim = starts.shape
    y = np.empty(dim)
    g = np.empty(dim)
    trial = np.empty(dim)
    gt = np.empty(dim)
    proj = np.empty(width)
    for s in range(n):
        norm = 0.0
        for d in range(dim):
            norm += starts[s, d] * starts[s, d]
        norm = np.sqrt(norm)
        for d in range(dim):
            y[d] = starts[s, d] / norm
        f = _phi_grad(y, flat, k, width, cone, scales, q1, center, zero, g, proj)
        step = first_step
        for _ in range(steps):
            gy = 0.0
            for d in range(dim):
                gy += g[d] * y[d]
            size = 0.0
            for d in range(dim):
                t = g[d] - gy * y[d]
                size += t * t
            size = np.sqrt(size)
            if not (size > zero and step > 1e-7):
                break
            cs = np.cos(step)
            sn = np.sin(step)
            tn = 0.0
            for d in range(dim):
                trial[d] = cs * y[d] - sn * (g[d] - gy * y[d]) / size
                tn += trial[d] * trial[d]
            tn = np.sqrt(tn)
            for d in range(dim):
                trial[d] /= tn
            ft = _phi_grad(trial, flat, k, width, cone, scales, q1, center, zero, gt, proj)
            if ft < f:
                f = ft
                for d in range(dim):
                    y[d] = trial[d]
                    g[d] = gt[d]
                step = min(step * 1.5, 0.5)
            else:
                step *= 0.3
        for d in range(dim):
            out_dirs[s, d] = y[d]
        out_values[s] = f
