"""Ego vehicle: the numerically stable discrete dynamic bicycle model (docs/vehicle_model.md; Ge et al., IEEE IV 2021).

State (world frame, body velocities): x, y (m), phi (rad), u (longitudinal speed, m/s), v (lateral speed, m/s),
w (yaw rate, rad/s), plus the actuator states xi (steering wheel angle, rad) and acc_x (longitudinal acceleration,
m/s^2).

Interpretations where the paper is silent (documented choices, all configurable):

* steering: the action's increment is applied to the steering wheel, xi_exp = clip(xi + dxi, -xi_max, xi_max), and the
  wheel tracks xi_exp within the step (the paper's real vehicle shows ~0.1 s lag, i.e. one step); front wheel angle
  delta = xi / steering_ratio with ``steering_ratio = 16`` and ``xi_max = 7.85 rad`` (450 deg, delta_max ~ 0.49 rad);
* longitudinal: acc_x follows acc_x_exp through a first-order lag with time constant ``acc_time_constant = 0.3 s``,
  discretised exactly (zero-order hold): acc_x+ = acc_x + (1 - exp(-dt / tau)) (acc_x_exp - acc_x); then
  u+ = u + dt acc_x+. No reversing: u is floored at 0 and acc_x is reduced to what was actually achieved;
* acc_y is the body-frame lateral acceleration (v+ - v) / dt + u w (m/s^2);
* position and heading are integrated with the *old* velocities (explicit, as in the reference model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from edsac_envs.core.geometry import box_corners


@dataclass
class VehicleParams:
    """Parameters of the ego's dynamic bicycle model (docs/vehicle_model.md: the paper's lab's values).

    :param kf: front cornering stiffness (N/rad, negative by the model's convention)
    :param kr: rear cornering stiffness (N/rad, negative)
    :param lf: CoG to front axle (m)
    :param lr: CoG to rear axle (m)
    :param mass: mass (kg)
    :param iz: yaw moment of inertia (kg m^2)
    :param length: body length (m)
    :param width: body width (m)
    :param steering_ratio: steering wheel angle / front wheel angle (-)
    :param xi_max: steering wheel angle bound (rad)
    :param acc_time_constant: first-order lag of acc_x behind acc_x_exp (s); 0 = no lag
    """

    kf: float = -128916.0
    kr: float = -85944.0
    lf: float = 1.06
    lr: float = 1.85
    mass: float = 1412.0
    iz: float = 1536.7
    length: float = 4.8
    width: float = 1.8
    steering_ratio: float = 16.0
    xi_max: float = 7.85
    acc_time_constant: float = 0.3

    def linear_yaw_rate(self, u: float, delta: float) -> float:
        """Steady-state yaw rate (rad/s) of the linear bicycle model at speed ``u`` (m/s), front angle ``delta`` (rad).

        r = u delta / (L + K u^2) with the understeer term K = m (lr Cr - lf Cf) / (L Cf Cr), Cf = -kf, Cr = -kr.
        """
        cf, cr = -self.kf, -self.kr
        wheelbase = self.lf + self.lr
        k_us = self.mass * (self.lr * cr - self.lf * cf) / (wheelbase * cf * cr)
        return u * delta / (wheelbase + k_us * u * u)


class EgoVehicle:
    """The ego's state and its discrete dynamics (scalar Python floats: one vehicle, no numpy overhead).

    :param params: model parameters
    """

    params: VehicleParams
    x: float
    y: float
    phi: float
    u: float
    v: float
    w: float
    xi: float
    acc_x: float
    acc_y: float
    xi_exp: float

    def __init__(self, params: VehicleParams | None = None) -> None:
        self.params = params or VehicleParams()
        self.set_state(0.0, 0.0, 0.0, 0.0)

    def set_state(
        self,
        x: float,
        y: float,
        phi: float,
        u: float,
        v: float = 0.0,
        w: float = 0.0,
        xi: float = 0.0,
        acc_x: float = 0.0,
        acc_y: float = 0.0,
    ) -> None:
        """Set the full state (m, m, rad, m/s, m/s, rad/s, rad, m/s^2, m/s^2)."""
        self.x, self.y, self.phi = float(x), float(y), float(phi)
        self.u, self.v, self.w = float(u), float(v), float(w)
        self.xi, self.acc_x, self.acc_y = float(xi), float(acc_x), float(acc_y)
        self.xi_exp = self.xi

    @property
    def delta(self) -> float:
        """Front wheel angle (rad)."""
        return self.xi / self.params.steering_ratio

    def step(self, dxi: float, acc_x_exp: float, dt: float) -> None:
        """Advance by ``dt`` seconds given the steering wheel increment ``dxi`` (rad) and expected acceleration (m/s^2)."""
        p = self.params
        self.xi_exp = min(max(self.xi + dxi, -p.xi_max), p.xi_max)
        self.xi = self.xi_exp
        delta = self.xi / p.steering_ratio
        if p.acc_time_constant > 0:
            acc = self.acc_x + (1.0 - math.exp(-dt / p.acc_time_constant)) * (acc_x_exp - self.acc_x)
        else:
            acc = acc_x_exp
        x, y, phi, u, v, w = self.x, self.y, self.phi, self.u, self.v, self.w
        c, s = math.cos(phi), math.sin(phi)
        # docs/vehicle_model.md (Ge et al. 2021): denominators stay positive at u = 0 since kf, kr < 0.
        kf, kr, lf, lr, m, iz = p.kf, p.kr, p.lf, p.lr, p.mass, p.iz
        v_new = (m * u * v + dt * (lf * kf - lr * kr) * w - dt * kf * delta * u - dt * m * u * u * w) / (
            m * u - dt * (kf + kr)
        )
        w_new = (iz * u * w + dt * (lf * kf - lr * kr) * v - dt * lf * kf * delta * u) / (
            iz * u - dt * (lf * lf * kf + lr * lr * kr)
        )
        u_new = u + dt * acc
        if u_new < 0.0:  # no reversing: the achieved acceleration is what brought u to 0
            acc = -u / dt
            u_new = 0.0
        self.x = x + dt * (u * c - v * s)
        self.y = y + dt * (u * s + v * c)
        self.phi = phi + dt * w
        self.acc_y = (v_new - v) / dt + u * w
        self.u, self.v, self.w, self.acc_x = u_new, v_new, w_new, acc

    def corners(self) -> np.ndarray:
        """World xy of the body's 4 corners (m), shape (4, 2): front-left, front-right, rear-right, rear-left."""
        return box_corners(
            np.array([self.x]),
            np.array([self.y]),
            np.array([self.phi]),
            np.array([self.params.length]),
            np.array([self.params.width]),
        )[0]
