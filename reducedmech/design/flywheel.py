"""The flywheel a full-turn cycle needs for a speed-fluctuation coefficient: the energy
fluctuation of the torque at constant speed, integrated spectrally."""

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError
from .common import DesignError

__all__ = ["energy_fluctuation", "energy_curves", "Flywheel", "flywheel"]


def energy_fluctuation(tau, refine=16):
    """Largest fluctuation ``max E - min E`` of ``E(phi) = int (tau - mean tau) dphi`` over
    one period of a periodic ``tau`` sampled at N equal steps of a full turn.

    Integrated term by term in its Fourier series (exact for a trigonometric polynomial
    of degree < N/2, spectrally accurate for a smooth ``tau``) and evaluated on a grid
    ``refine`` times finer. Returns ``(dE, E_fine, phi_fine_fraction)`` with ``E`` [J per
    rad of tau's unit, i.e. J for tau in N m] at the fractions ``k / (refine N)`` of the
    turn from the sweep's start.
    """
    E = energy_curves(np.asarray(tau, float)[None, :], refine)[0]
    E -= E[0]
    m = len(E)
    return float(E.max() - E.min()), E, np.arange(m) / m


def energy_curves(tau, refine=16):
    """:func:`energy_fluctuation`'s ``E`` (up to a constant) of every row of ``tau`` (rows
    of N equal steps of a full turn), the rows at once: shape (rows, refine N)."""
    tau = np.asarray(tau, float)
    n = tau.shape[1]
    c = np.fft.rfft(tau - tau.mean(axis=1, keepdims=True), axis=1)
    k = np.arange(c.shape[1])
    C = np.zeros_like(c)
    C[:, 1:] = c[:, 1:] / (1j * k[1:])  # d/dphi e^{ik phi} = ik e^{ik phi}; phi in rad over one turn of 2 pi
    if n % 2 == 0:
        C[:, -1] = 0.0  # the Nyquist term has no antiderivative on the grid
    return np.fft.irfft(C, n=refine * n, axis=1) * refine


@dataclass
class Flywheel:
    """A flywheel for a speed-fluctuation coefficient ``delta = (w_max - w_min) / w_mean``.

    ``dE`` [J] is the largest fluctuation of the energy ``int (tau - tau_mean) dphi`` over a
    cycle at the constant speed ``omega`` [rad/s] (the driver supplying its mean torque
    ``tau_mean`` [N m]); ``J_required = dE / (delta omega^2)`` [kg m^2] the reduced moment
    of inertia that keeps the fluctuation within ``delta``; ``J_mean`` the mechanism's own
    mean ``J*_q``; ``J_fly = max(J_required - J_mean, 0)`` the flywheel to add on the
    driver.
    """

    delta: float
    omega: float
    tau_mean: float
    dE: float
    J_required: float
    J_mean: float
    J_fly: float
    phi_Emax: float
    phi_Emin: float

    def as_dict(self):
        return dict(self.__dict__)


def flywheel(phi, tau, Jstar, omega, delta):
    """The flywheel estimate (:class:`Flywheel`) from a full-turn cycle: ``phi`` (N,) at
    equal steps of one turn, the torque ``tau`` (N,) [N m] needed at the constant speed
    ``omega`` [rad/s], the mechanism's ``Jstar`` (N,) [kg m^2]."""
    if not delta > 0:
        raise SpecError(f"the speed-fluctuation coefficient must be positive, got {delta:g}", where="--delta",
                        hint="e.g. --delta 0.02")
    if omega == 0:
        raise DesignError("the flywheel needs a nonzero speed", where="--rate",
                          hint="give the driver's speed: --rate W")
    dE, E, frac = energy_fluctuation(tau)
    w2 = float(omega) ** 2
    Jreq = dE / (delta * w2)
    Jm = float(np.mean(Jstar))
    phi0 = float(phi[0])
    at_max = phi0 + 2 * math.pi * float(frac[int(np.argmax(E))])
    at_min = phi0 + 2 * math.pi * float(frac[int(np.argmin(E))])
    return Flywheel(float(delta), float(abs(omega)), float(np.mean(tau)), dE, Jreq, Jm, max(Jreq - Jm, 0.0),
                    at_max, at_min)
