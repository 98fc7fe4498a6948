"""A small independent lidar for perception tests: ray-casts physical circles and segments.

Independent of sim.raycast on purpose (the perception tests must not share the simulator's
bugs): plain numpy, one beam direction array against each shape.
"""

import math

import numpy as np

RANGE_MIN, RANGE_MAX = 0.12, 8.0


def circle(centre, radius):
    """A physical circle (centre (x, y), radius)."""
    return ('circle', complex(*centre), float(radius))


def segment(a, b):
    """A physical wall segment from a to b."""
    return ('segment', complex(*a), complex(*b))


def box(centre, width, height, yaw=0.0):
    """The four sides of a width × height box as segments."""
    c, turn = complex(*centre), complex(math.cos(yaw), math.sin(yaw))
    corners = [c + turn * complex(sx * width / 2, sy * height / 2)
               for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return [segment((p.real, p.imag), (q.real, q.imag))
            for p, q in zip(corners, corners[1:] + corners[:1])]


def cast(shapes, pose=(0.0, 0.0, 0.0), beams=360, sigma=0.0, dropout=0.0, rng=None,
         range_max=RANGE_MAX):
    """Ranges of a full-circle scan (angle_min = -π, increment 2π/beams) from ``pose``:
    nearest hit per beam, Gaussian range noise ``sigma``, a fraction ``dropout`` of the beams
    replaced by +inf (no return), beyond ``range_max`` +inf."""
    theta = pose[2] - math.pi + 2.0 * math.pi * np.arange(beams) / beams
    d = np.exp(1j * theta)
    origin = complex(pose[0], pose[1])
    best = np.full(beams, np.inf)
    for kind, p, q in shapes:
        if kind == 'circle':
            w = p - origin
            b = (d.conjugate() * w).real
            disc = b * b - (abs(w) ** 2 - q * q)
            root = np.sqrt(np.maximum(disc, 0.0))
            hit = np.where((disc >= 0.0) & (b - root > 0.0), b - root, np.inf)
        else:
            u = q - p
            den = (d * np.conj(u)).imag
            with np.errstate(divide='ignore', invalid='ignore'):
                t = ((p - origin) * np.conj(u)).imag / den
                s = ((origin + t * d - p) * np.conj(u)).real / abs(u) ** 2
            hit = np.where((t > 0.0) & (s >= 0.0) & (s <= 1.0), t, np.inf)
        best = np.minimum(best, hit)
    if sigma:
        best = best + rng.normal(0.0, sigma, beams)
    if dropout:
        best[rng.random(beams) < dropout] = np.inf
    best[best > range_max] = np.inf
    return best


def increment(beams=360):
    """Angle increment of :func:`cast`'s scans."""
    return 2.0 * math.pi / beams
