"""Isotropic linear elasticity: the Lamé parameters of Young's modulus E and Poisson's ratio ν,
λ = E ν / ((1 + ν)(1 − 2ν)) and μ = G = E / (2 (1 + ν)), the shear modulus."""
from __future__ import annotations


def lame(E: float, nu: float):
    """Lamé parameters (lambda, mu) of an isotropic material; mu is the shear modulus G."""
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
