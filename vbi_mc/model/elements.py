"""Beam element kernels of the simplified 3-D bridge model (paper Section 3.1, Fig. 4).

Each node carries three degrees of freedom, in this order: vertical deflection v (positive
downward), bending rotation θ = dv/dx and torsional rotation φ about the girder axis. Bending uses
the cubic Hermite (Euler-Bernoulli) element with a consistent translational mass ρA; torsion uses
the linear St-Venant element with stiffness GJ and a consistent polar mass ρ·Ip
(Przemieniecki 1968). Bending and torsion are uncoupled because the shear centre is taken at the
centroid, as in the paper.

All functions are pure: they take element properties and a local coordinate ξ = (x - x_i)/ℓ in
[0, 1] and return arrays. Element DOF order: [v_i, θ_i, φ_i, v_j, θ_j, φ_j].
"""

import numpy as np

BENDING_DOFS = np.array([0, 1, 3, 4])
TORSION_DOFS = np.array([2, 5])
# E·I, G·J or a mass per length beyond this is a units slip (a box girder's E·I is about 1e12
# N·m²); below it, 12·E·I/ℓ³ of elements down to a micrometre cannot overflow
LARGEST_PROPERTY = 1e200


def check_properties(where, properties):
    """Refuse element properties that would overflow the element matrices (inf, and inf − inf
    a NaN in the assembly): ``properties`` lists (field, its value, what it makes, that
    product); a NaN product or one beyond LARGEST_PROPERTY raises a ValueError naming the
    field of ``where``."""
    for field, value, what, product in properties:
        if not product <= LARGEST_PROPERTY:
            raise ValueError(f"{where}.{field} = {value!r} makes {what} = {product:.6g}, beyond "
                             f"the {LARGEST_PROPERTY:.0e} the element matrices can hold: check "
                             "the section's units")


def hermite(xi, length):
    """Cubic Hermite shape functions and their x-derivatives.

    Parameters
    ----------
    xi : array_like
        Local coordinate(s) in [0, 1].
    length : array_like
        Element length(s) ℓ in m, broadcast against ``xi``.

    Returns
    -------
    ndarray, shape (3, ..., 4)
        ``[N, dN/dx, d²N/dx²]`` for the DOFs [v_i, θ_i, v_j, θ_j].
    """
    xi = np.asarray(xi, dtype=float)
    ell = np.broadcast_to(np.asarray(length, dtype=float), xi.shape)
    x2, x3 = xi * xi, xi * xi * xi
    n = np.stack([1 - 3 * x2 + 2 * x3, ell * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, ell * (x3 - x2)],
                 axis=-1)
    dn = np.stack([(-6 * xi + 6 * x2) / ell, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / ell,
                   3 * x2 - 2 * xi], axis=-1)
    ddn = np.stack([(-6 + 12 * xi) / ell**2, (-4 + 6 * xi) / ell, (6 - 12 * xi) / ell**2,
                    (6 * xi - 2) / ell], axis=-1)
    return np.stack([n, dn, ddn])


def linear(xi, length):
    """Linear shape functions of the torsion element and their x-derivative.

    Returns
    -------
    ndarray, shape (2, ..., 2)
        ``[L, dL/dx]`` for the DOFs [φ_i, φ_j].
    """
    xi = np.asarray(xi, dtype=float)
    ell = np.broadcast_to(np.asarray(length, dtype=float), xi.shape)
    n = np.stack([1 - xi, xi], axis=-1)
    dn = np.stack([-1 / ell, 1 / ell], axis=-1)
    return np.stack([n, dn])


def contact_rows(xi, length, eccentricity):
    """Interpolation rows of the rail displacement v + e·φ over the six element DOFs.

    A load P at eccentricity e is work-conjugate to v + e·φ at its position, so the same rows
    give the consistent nodal loads (force through the Hermite functions, torque P·e through the
    linear ones) and the rail displacement under an axle.

    Returns
    -------
    ndarray, shape (3, ..., 6)
        Rows for the rail displacement and its first and second x-derivatives. The torsional
        part of the second derivative is zero because the torsion element is linear.
    """
    h = hermite(xi, length)
    lin = linear(xi, length)
    e = np.asarray(eccentricity, dtype=float)[..., None]
    rows = np.zeros(h.shape[:-1] + (6,))
    rows[..., BENDING_DOFS] = h
    rows[0][..., TORSION_DOFS] = e * lin[0]
    rows[1][..., TORSION_DOFS] = e * lin[1]
    return rows


def bending_stiffness(ei, length):
    """Euler-Bernoulli element stiffness (4×4) for the DOFs [v_i, θ_i, v_j, θ_j]."""
    ell = length
    k = np.array([[12, 6 * ell, -12, 6 * ell],
                  [6 * ell, 4 * ell**2, -6 * ell, 2 * ell**2],
                  [-12, -6 * ell, 12, -6 * ell],
                  [6 * ell, 2 * ell**2, -6 * ell, 4 * ell**2]])
    return ei / ell**3 * k


def bending_mass(mass_per_length, length):
    """Consistent translational mass (4×4) of the Hermite element (rotary inertia neglected)."""
    ell = length
    m = np.array([[156, 22 * ell, 54, -13 * ell],
                  [22 * ell, 4 * ell**2, 13 * ell, -3 * ell**2],
                  [54, 13 * ell, 156, -22 * ell],
                  [-13 * ell, -3 * ell**2, -22 * ell, 4 * ell**2]])
    return mass_per_length * ell / 420.0 * m


def torsion_stiffness(gj, length):
    """St-Venant torsion element stiffness (2×2)."""
    return gj / length * np.array([[1.0, -1.0], [-1.0, 1.0]])


def torsion_mass(polar_mass_per_length, length):
    """Consistent polar mass (2×2) of the linear torsion element, ρ·Ip·ℓ/6·[[2, 1], [1, 2]]."""
    return polar_mass_per_length * length / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])


def element_matrices(ei, gj, mass_per_length, polar_mass_per_length, length):
    """Stiffness and mass (6×6 each) of one 3-D beam element in the DOF order of this module."""
    k = np.zeros((6, 6))
    m = np.zeros((6, 6))
    k[np.ix_(BENDING_DOFS, BENDING_DOFS)] = bending_stiffness(ei, length)
    m[np.ix_(BENDING_DOFS, BENDING_DOFS)] = bending_mass(mass_per_length, length)
    k[np.ix_(TORSION_DOFS, TORSION_DOFS)] = torsion_stiffness(gj, length)
    m[np.ix_(TORSION_DOFS, TORSION_DOFS)] = torsion_mass(polar_mass_per_length, length)
    return k, m
