"""Dryden turbulence: a mean wind with gusts, and the drag it puts on each drone.

The gust is the low-altitude Dryden model of MIL-F-8785C (also in MIL-HDBK-1797): three
independent Gaussian components in the turbulence axes, longitudinal ``u`` (along the
mean wind's horizontal direction), lateral ``v`` (horizontal, to its left) and vertical
``w`` (world z), with the one-sided spectra (rad/s; ``∫₀^∞ Φ(ω) dω = σ²``)

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²

and Φ_w as Φ_v with ``L_w``, ``σ_w``. The frozen-field (Taylor) hypothesis turns the
standard's spatial spectra into these temporal ones with the airspeed ``V`` (m/s), the
mean wind's speed, at least :data:`MIN_AIRSPEED`. At the altitude ``h`` (in feet, below
1000 ft) the standard's low-altitude scales are

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    σ_u / σ_w = σ_v / σ_w = 1 / (0.177 + 0.000823 h)^0.4.

Each component is white noise through its forming filter (first order for ``u``,
second order for ``v`` and ``w``), sampled exactly at the control period: the
filters' state transition and the covariance of the noise over one period come from
one matrix exponential (Van Loan's method), and the state starts from its stationary
distribution. The air velocity is held over each period. The drag neglects the
drones' own velocity (the robot hovers or moves at a few dm/s, a wind blows at a few
m/s; and the forces, free of the state, can be computed before a run): each drone's CoM
feels ``F = ½ ρ C_dA |w| w`` with ``w`` the air velocity (mean wind + gust). Both
drones see the same gust: the robot spans about 1 m, less than the length scales
(L_w = h, 10 m by default; an altitude near 1 m would make the shared gust a coarse
approximation).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

FOOT = 0.3048
"""One foot (m): the standard's formulas take the altitude in feet."""
AIR_DENSITY = 1.225
"""ρ, the air's density at sea level (kg/m³)."""
MIN_AIRSPEED = 1.0
"""The smallest airspeed ``V`` (m/s) the frozen-field hypothesis is given: a mean wind
slower than this (calm air included) advects the gusts at 1 m/s."""
MAX_ALTITUDE = 1000.0 * FOOT
"""The highest altitude (m) of the standard's low-altitude form: 1000 ft."""
_SEED_TAG = 0x44525944  # the turbulence's own stream of the run's seed: "DRYD"


def dryden_scales(altitude: float, gust_intensity: float) -> tuple[np.ndarray, np.ndarray]:
    """The length scales (L_u, L_v, L_w) (3,) (m) and intensities (σ_u, σ_v, σ_w) (3,) (m/s).

    MIL-F-8785C, low altitude: ``altitude`` h (m, 0 < h ≤ 304.8) and ``gust_intensity``
    σ_w (m/s), the vertical intensity; the formulas of the module's docstring.
    """
    feet = altitude / FOOT
    base = 0.177 + 0.000823 * feet
    horizontal = feet / base**1.2 * FOOT
    ratio = 1.0 / base**0.4
    lengths = np.array([horizontal, horizontal, altitude])
    return lengths, gust_intensity * np.array([ratio, ratio, 1.0])


def dryden_spectrum(
    omega: ArrayLike, sigma: float, length: float, airspeed: float, longitudinal: bool
) -> np.ndarray:
    """The one-sided Dryden spectrum Φ(ω) ((m/s)² per rad/s) at ``omega`` (rad/s, any shape).

    ``longitudinal``: Φ_u's first-order form, else Φ_v's (and Φ_w's) second-order one;
    ``sigma`` (m/s), ``length`` (m), ``airspeed`` V (m/s). Its integral over
    ``0 ≤ ω < ∞`` is ``sigma²``.
    """
    x = length * np.asarray(omega, dtype=float) / airspeed
    scale = sigma**2 * length / (math.pi * airspeed)
    if longitudinal:
        return 2.0 * scale / (1.0 + x**2)
    return scale * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2


def dryden_autocorrelation(
    lag: ArrayLike, sigma: float, length: float, airspeed: float, longitudinal: bool
) -> np.ndarray:
    """The Dryden autocovariance R(τ) ((m/s)²) at ``lag`` τ (s, any shape).

    ``σ² e^(−ξ)`` for ``u``, ``σ² e^(−ξ) (1 − ξ/2)`` for ``v`` and ``w``, with
    ``ξ = V |τ| / L``: the Fourier transforms of :func:`dryden_spectrum`.
    """
    xi = airspeed * np.abs(np.asarray(lag, dtype=float)) / length
    if longitudinal:
        return sigma**2 * np.exp(-xi)
    return sigma**2 * np.exp(-xi) * (1.0 - 0.5 * xi)


def turbulence_axes(mean_wind: ArrayLike) -> np.ndarray:
    """The turbulence axes (3, 3) in the world frame, one a row: ``u``, ``v``, ``w``.

    ``u`` along the mean wind's horizontal part (world x when it has none), ``w`` the
    world's z (up), ``v = w × u``.
    """
    horizontal = np.array([*np.asarray(mean_wind, dtype=float)[:2], 0.0])
    norm = float(np.linalg.norm(horizontal))
    u = horizontal / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    w = np.array([0.0, 0.0, 1.0])
    return np.array([u, np.cross(w, u), w])


def forming_filter(
    sigma: float, length: float, airspeed: float, longitudinal: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State space (A, B, C) of the filter that turns unit white noise into the gust.

    ``ẋ = A x + B η``, gust ``C x``, with η white of unit intensity (``E η(t) η(s) =
    δ(t − s)``): ``H(s) = σ √(2T) / (1 + T s)`` for ``u`` (x (1,)), ``σ √T (1 + √3 T s) /
    (1 + T s)²`` for ``v`` and ``w`` (x (2,)), ``T = L / V`` (s); ``|H(iω)|² = π Φ(ω)``.
    """
    tau = length / airspeed
    if longitudinal:
        gain = sigma * math.sqrt(2.0 * tau)
        return np.array([[-1.0 / tau]]), np.array([[1.0]]), np.array([[gain / tau]])
    gain = sigma * math.sqrt(tau)
    a = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    c = np.array([[gain / tau**2, gain * math.sqrt(3.0) / tau]])
    return a, np.array([[0.0], [1.0]]), c


def expm(matrix: np.ndarray) -> np.ndarray:
    """The matrix exponential of a square ``matrix`` (n, n): scaling, Taylor, squaring."""
    norm = float(np.abs(matrix).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    scaled = matrix / 2.0**squarings
    result = term = np.eye(len(matrix))
    for k in range(1, 20):  # ‖scaled‖ ≤ 1/4: the terms fall below 1e-16 well before
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def discretise(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact sampling at ``dt`` (s) of ``ẋ = A x + B η`` (η unit white noise).

    Returns the transition ``F = e^(A dt)`` (n, n) and the covariance (n, n) of the
    noise a period adds, ``Q = ∫₀^dt e^(A s) B Bᵀ e^(Aᵀ s) ds``, both from one
    exponential of Van Loan's matrix ``[[−A, B Bᵀ], [0, Aᵀ]] dt``.
    """
    n = len(a)
    van_loan = np.zeros((2 * n, 2 * n))
    van_loan[:n, :n] = -a
    van_loan[:n, n:] = b @ b.T
    van_loan[n:, n:] = a.T
    exponential = expm(van_loan * dt)
    transition = exponential[n:, n:].T
    noise = transition @ exponential[:n, n:]
    return transition, 0.5 * (noise + noise.T)


def stationary_covariance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The stationary covariance P (n, n) of ``ẋ = A x + B η``: ``A P + P Aᵀ + B Bᵀ = 0``."""
    n = len(a)
    identity = np.eye(n)
    lyapunov = np.kron(identity, a) + np.kron(a, identity)
    p = np.linalg.solve(lyapunov, -(b @ b.T).reshape(-1)).reshape(n, n)
    return 0.5 * (p + p.T)


def _root(covariance: np.ndarray) -> np.ndarray:
    """A square root S (n, n) of a covariance (n, n), ``S Sᵀ = covariance`` (eigenvalues ≥ 0)."""
    values, vectors = np.linalg.eigh(covariance)
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def drag_forces(air_velocity: ArrayLike, drag_area: float) -> np.ndarray:
    """The drag (2, 3) on drone 1 and drone 2 (N, world frame) in air of ``air_velocity`` (3,).

    ``½ ρ C_dA |w| w`` on each, with ``drag_area`` C_dA (m²) and ρ :data:`AIR_DENSITY`.
    """
    w = np.asarray(air_velocity, dtype=float)
    force = 0.5 * AIR_DENSITY * drag_area * float(np.linalg.norm(w)) * w
    return np.array([force, force])


class DrydenTurbulence:
    """A mean wind with Dryden gusts (MIL-F-8785C, low altitude), as drag on each drone.

    Parameters
    ----------
    mean_wind : (3,) array
        The mean wind, world frame (m/s).
    gust_intensity : float
        σ_w, the vertical gust intensity (m/s); σ_u = σ_v follow from the altitude
        (:func:`dryden_scales`). 0: the mean wind alone, steady.
    altitude : float
        h (m, 0 < h ≤ 304.8), from which the length scales follow.
    drag_area : float
        C_dA of each drone (m²).
    dt : float
        The period (s) the air velocity is sampled at and held over.
    seed : int
        The run's seed; the gusts draw from a stream of their own, ``[seed, "DRYD"]``.

    The airspeed of the frozen-field hypothesis is ``V = max(|mean_wind|,``
    :data:`MIN_AIRSPEED` ``)``. :meth:`step` returns the drag for the coming period;
    :attr:`air_velocity` is the air velocity (3,) of that period (before the first step:
    of the first period). The same seed gives the same gusts.

    Examples
    --------
    >>> from flypar.world import DrydenTurbulence
    >>> air = DrydenTurbulence((3.0, 0.0, 0.0), 0.0, 10.0, 0.05, 1e-3, seed=0)
    >>> air.step()[0].round(4)  # ½ ρ C_dA |w| w on drone 1 (N)
    array([0.2756, 0.    , 0.    ])
    """

    def __init__(
        self,
        mean_wind: ArrayLike,
        gust_intensity: float,
        altitude: float,
        drag_area: float,
        dt: float,
        seed: int,
    ) -> None:
        self.mean_wind = np.array(mean_wind, dtype=float)
        self.drag_area = float(drag_area)
        self.airspeed = max(float(np.linalg.norm(self.mean_wind)), MIN_AIRSPEED)
        """V (m/s), the airspeed that turns the spatial spectra into temporal ones."""
        self.lengths, self.intensities = dryden_scales(altitude, gust_intensity)
        """(L_u, L_v, L_w) (m) and (σ_u, σ_v, σ_w) (m/s)."""
        self.axes = turbulence_axes(self.mean_wind)
        """(3, 3) the turbulence axes u, v, w in the world frame, one a row."""
        self._build(dt)
        self._rng = np.random.default_rng([int(seed), _SEED_TAG])
        self._state = _root(self._covariance) @ self._rng.standard_normal(5)
        self.air_velocity = self._air()
        """(3,) the air velocity of the current period (m/s, world frame)."""

    def _build(self, dt: float) -> None:
        """The three filters as one of 5 states (u: 1, v: 2, w: 2), sampled at ``dt``."""
        self._transition = np.zeros((5, 5))
        self._noise_root = np.zeros((5, 5))
        self._covariance = np.zeros((5, 5))
        self._output = np.zeros((3, 5))
        start = 0
        for component in range(3):
            a, b, c = forming_filter(
                self.intensities[component],
                self.lengths[component],
                self.airspeed,
                component == 0,
            )
            block = slice(start, start + len(a))
            transition, noise = discretise(a, b, dt)
            self._transition[block, block] = transition
            self._noise_root[block, block] = _root(noise)
            self._covariance[block, block] = stationary_covariance(a, b)
            self._output[component, block] = c[0]
            start += len(a)

    def _air(self) -> np.ndarray:
        """The air velocity (3,) of the current state: mean wind + gust (m/s, world frame)."""
        return self.mean_wind + self.axes.T @ (self._output @ self._state)

    def autocovariance(self, lag: int) -> np.ndarray:
        """The sampled gust's autocovariance (u, v, w) (3,) at ``lag`` periods ((m/s)²).

        From the discrete model: ``C Fᵏ P Cᵀ``, diagonal; :func:`dryden_autocorrelation`
        at ``lag · dt`` is its exact value.
        """
        power = np.linalg.matrix_power(self._transition, int(lag))
        return np.diag(self._output @ power @ self._covariance @ self._output.T)

    def step(self) -> np.ndarray:
        """The drag (2, 3) on drone 1 and drone 2 for the coming period (N, world frame).

        Advances the gust by one period; :attr:`air_velocity` is the air of the period
        returned.
        """
        air = self._air()
        self.air_velocity = air
        self._state = self._transition @ self._state + self._noise_root @ (
            self._rng.standard_normal(5)
        )
        return drag_forces(air, self.drag_area)


__all__ = [
    "AIR_DENSITY",
    "MAX_ALTITUDE",
    "MIN_AIRSPEED",
    "DrydenTurbulence",
    "discretise",
    "drag_forces",
    "dryden_autocorrelation",
    "dryden_scales",
    "dryden_spectrum",
    "forming_filter",
    "stationary_covariance",
    "turbulence_axes",
]
