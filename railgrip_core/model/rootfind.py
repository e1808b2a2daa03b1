"""The Illinois variant of regula falsi, the root finder of every onset search in the pure-Python steppers.

An onset (|T| reaching its limit inside a step) is a root of a smooth gap g(s) on a bracket [a, b] of the step
fraction with g(a) < 0 < g(b).  Regula falsi keeps the bracket; the Illinois rule (halve the value kept at the
end that stayed twice running) restores superlinear convergence when the gap is convex or concave, as the gap
of a stick force nearly always is.  The compiled onset searches (`stick_loop._onset`,
`single_axle_loop._onset_fraction`) run its loop with its bracket rule `illinois_bracket` compiled as it is
(tests/test_vehicle.py and tests/test_single_axle_loop.py hold them to the Python paths bit for bit).

Reference: Dowell & Jarratt, "A modified regula falsi method for computing the root of an equation", BIT 11
(1971) 168-174.
"""

from __future__ import annotations

from typing import Any, Callable


def illinois(g: Callable[[float], tuple[float, Any]], a: float, fa: float, b: float, fb: float, tol: float,
             max_iter: int) -> tuple[float, Any]:
    """A root c of g in [a, b], g(a) = fa < 0 < fb = g(b): (c, what g returned beside its value at c).

    Stops at g(c) == 0, |g(c)| < tol or a bracket narrower than 1e-15, or after max_iter evaluations.
    """
    c, extra, side = 1.0, None, 0
    for _ in range(max_iter):
        c = (a * fb - b * fa) / (fb - fa)
        fc, extra = g(c)
        if fc == 0.0 or b - a <= 1e-15 or abs(fc) < tol:
            return c, extra
        a, fa, b, fb, side = illinois_bracket(a, fa, b, fb, c, fc, side)
    return c, extra


def illinois_bracket(a: float, fa: float, b: float, fb: float, c: float, fc: float, side: int):
    """The bracket after the evaluation g(c) = fc: c replaces the end of its sign, and the value kept at the
    other end is halved when that end stayed twice running (`side`: -1 or 1, the end replaced last; 0 at the
    start); returns (a, fa, b, fb, side).  numba-compilable: `single_axle_loop` compiles it as it is."""
    if fc < 0.0:
        a, fa = c, fc
        if side == -1:
            fb *= 0.5
        side = -1
    else:
        b, fb = c, fc
        if side == 1:
            fa *= 0.5
        side = 1
    return a, fa, b, fb, side
