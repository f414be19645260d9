"""Closed-form and modal references shared by the tests and by `scripts/deck_filter_check.py`."""

import math

import numpy as np
import scipy.signal


def modal_midspan_acceleration(train, v, span, m, ei, zeta, modes, dt):
    """Peak mid-span acceleration of a simply supported beam (mass m per metre, stiffness EI,
    modal damping ζ) under a train of moving forces at v m/s, summing the given modes in full:
    each modal equation is integrated exactly for a piecewise-linear force (first-order hold)."""
    s, loads = train.axle_positions, train.static_loads
    t = np.arange(0.0, (span + s[-1]) / v + 0.5, dt)
    x = v * t[:, None] - s[None, :]
    on = (x >= 0.0) & (x <= span)
    acc = np.zeros_like(t)
    for n in modes:
        w = (n * np.pi / span) ** 2 * math.sqrt(ei / m)
        force = 2.0 / (m * span) * np.where(on, loads * np.sin(n * np.pi * x / span), 0.0).sum(1)
        # q̈ = f − 2ζω q̇ − ω² q as the output of the exact first-order-hold discretisation,
        # filtered as a transfer function (what lsim computes, in compiled code)
        a = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
        ad, bd, cd, dd, _ = scipy.signal.cont2discrete(
            (a, np.array([[0.0], [1.0]]), np.array([[-w * w, -2 * zeta * w]]), np.array([[1.0]])),
            dt, method="foh")
        num, den = scipy.signal.ss2tf(ad, bd, cd, dd)
        acc += scipy.signal.lfilter(num[0], den, force) * math.sin(n * np.pi / 2)
    return np.abs(acc).max()
