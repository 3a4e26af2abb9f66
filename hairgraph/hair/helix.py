"""Helices: the curve of a curl, a coil or a ringlet (radius, pitch, handedness).

A helix of radius ``r`` (mm) and pitch ``P`` (mm of axis per turn) is
``x(t) = (r cos t, h r sin t, c t)`` with ``c = P / (2 pi)`` and handedness ``h = +1`` (right
handed) or ``-1`` (left handed). Its curvature is ``r / (r^2 + c^2)`` and its torsion
``h c / (r^2 + c^2)`` (1/mm), the same at every point.

A *helix element* (ALGORITHMS §8.2, the super-helix element of Bertails et al. 2006) is the
same curve described from its start: curvature ``kappa >= 0`` and signed torsion ``tau``
(1/mm), arc length ``s`` from a start frame ``(N, B, T)`` (normal, binormal, tangent, the
Frenet frame at s = 0). Its Darboux vector ``kappa B + tau T`` is fixed, so the frame turns
about the unit axis ``(kappa B + tau T) / omega`` at ``omega = sqrt(kappa^2 + tau^2)`` rad/mm;
``kappa = 0`` is a straight line, ``tau = 0`` a circle. :func:`helix_element` evaluates it in
closed form and :func:`helix_element_shape` turns ``(kappa, tau)`` into radius and pitch.
"""

from __future__ import annotations

import numpy as np

from hairgraph.hair.helix_kernels import element_into

__all__ = [
    "helix_curvature",
    "helix_element",
    "helix_element_shape",
    "helix_offsets",
    "helix_points",
    "helix_speed",
    "helix_torsion",
]


def _check_handedness(handedness: int) -> None:
    if handedness not in (1, -1):
        raise ValueError(f"helix: handedness must be +1 or -1, got {handedness}")


def helix_points(t: np.ndarray, radius: float, pitch: float, handedness: int = 1) -> np.ndarray:
    """Points of a helix about +z through the origin.

    Parameters
    ----------
    t : (...) float, angle along the helix, rad.
    radius : mm.  pitch : mm of axis per turn.  handedness : +1 right handed, -1 left handed.

    Returns
    -------
    (..., 3) float64, mm.
    """
    _check_handedness(handedness)
    t = np.asarray(t, dtype=np.float64)
    c = pitch / (2.0 * np.pi)
    return np.stack([radius * np.cos(t), handedness * radius * np.sin(t), c * t], axis=-1)


def helix_curvature(radius, pitch):
    """Curvature (1/mm) ``r / (r^2 + c^2)``, ``c = pitch / (2 pi)``; radius and pitch in mm."""
    c = np.asarray(pitch, dtype=np.float64) / (2.0 * np.pi)
    return radius / (np.asarray(radius, dtype=np.float64) ** 2 + c**2)


def helix_torsion(radius, pitch, handedness: int = 1):
    """Torsion (1/mm) ``h c / (r^2 + c^2)``, ``c = pitch / (2 pi)``; radius and pitch in mm."""
    _check_handedness(handedness)
    c = np.asarray(pitch, dtype=np.float64) / (2.0 * np.pi)
    return handedness * c / (np.asarray(radius, dtype=np.float64) ** 2 + c**2)


def helix_speed(radius, pitch):
    """Arc length of the helix per mm of its axis: ``sqrt(1 + (2 pi r / pitch)^2)``.

    ``radius`` and ``pitch`` (mm) broadcast; float32 inputs stay float32.
    """
    return np.sqrt(1.0 + (2 * np.pi * radius / pitch) ** 2)


def helix_offsets(s, radius, pitch, phase, handedness: int = 1) -> tuple:
    """Offsets of a helix from its axis in an axis frame ``(u, v)`` (e.g. a twist-free frame).

    Parameters
    ----------
    s : (...) float, mm along the axis.  radius, pitch : (...) mm, broadcasting with ``s``.
    phase : (...) rad at s = 0.  handedness : +1 right handed (u toward v), -1 left handed.

    Returns
    -------
    (du, dv) : two (...) arrays, mm, in the dtype of the inputs: ``r cos th``, ``h r sin th``
    with ``th = 2 pi s / pitch + phase``.
    """
    _check_handedness(handedness)
    th = 2 * np.pi * s / pitch + phase
    dv = radius * np.sin(th)
    return radius * np.cos(th), dv if handedness > 0 else -dv


def helix_element(s, curvature, torsion) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents of a helix element in its start frame (ALGORITHMS §8.2).

    Parameters
    ----------
    s : (...) float, mm of arc length from the start.
    curvature, torsion : (...) 1/mm, broadcasting with ``s`` (torsion signed: > 0 right handed).

    Returns
    -------
    points, tangents : (..., 3) float64 in the start frame's coordinates ``(N, B, T)``; the
    element starts at the origin along +T (the third axis) and first bends toward +N. With
    a start frame ``F = [N B T]`` (3, 3, columns) at ``p0`` the curve is ``p0 + F @ points``.
    Closed form ``(k f2, k t f1, s - k^2 f1)``
    (:func:`hairgraph.hair.helix_kernels.element_at`); exact for straight lines and circles.
    """
    s, k, t = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                    for a in (s, curvature, torsion)))
    pts = np.empty(s.shape + (3,))
    tan = np.empty(s.shape + (3,))
    element_into(np.ravel(s), np.ravel(k), np.ravel(t), pts.reshape(-1, 3), tan.reshape(-1, 3))
    return pts, tan


def helix_element_shape(curvature, torsion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radius, pitch and handedness of a helix element from its curvature and torsion.

    Parameters
    ----------
    curvature : (...) 1/mm, >= 0.  torsion : (...) 1/mm, signed.

    Returns
    -------
    radius : (...) mm, ``kappa / omega^2`` (0 for a straight line).
    pitch : (...) mm of axis per turn, ``2 pi |tau| / omega^2`` (0 for a circle or a line).
    handedness : (...) int8, +1 right handed (tau >= 0), -1 left handed.
    The inverse of :func:`helix_curvature` / :func:`helix_torsion`.
    """
    k = np.asarray(curvature, dtype=np.float64)
    t = np.asarray(torsion, dtype=np.float64)
    w2 = k * k + t * t
    safe = np.where(w2 > 0, w2, 1.0)
    radius = np.where(w2 > 0, k / safe, 0.0)
    pitch = np.where(w2 > 0, 2 * np.pi * np.abs(t) / safe, 0.0)
    return radius, pitch, np.where(t < 0, -1, 1).astype(np.int8)
