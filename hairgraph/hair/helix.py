"""Helices: the curve of a curl, a coil or a ringlet (radius, pitch, handedness).

A helix of radius ``r`` (mm) and pitch ``P`` (mm of axis per turn) is
``x(t) = (r cos t, h r sin t, c t)`` with ``c = P / (2 pi)`` and handedness ``h = +1`` (right
handed) or ``-1`` (left handed). Its curvature is ``r / (r^2 + c^2)`` and its torsion
``h c / (r^2 + c^2)`` (1/mm), the same at every point.
"""

from __future__ import annotations

import numpy as np

__all__ = ["helix_curvature", "helix_offsets", "helix_points", "helix_speed", "helix_torsion"]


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
