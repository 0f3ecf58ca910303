"""Trajectory rows and their evaluation.

A trajectory per axis: p(t) = alpha/120 t^5 + beta/24 t^4 + gamma/6 t^3 + a0/2 t^2 + v0 t + p0, as
a row of 19 float64: p0, v0, a0, alpha, beta, gamma (x, y, z each), duration."""

import numpy as np

COLUMNS = 19


def rows_from_trajectory(trajectory):
    """A rapidplan.v1.Trajectory message as a (19,) row."""
    t = trajectory
    vectors = [t.initial.position, t.initial.velocity, t.initial.acceleration, t.alpha, t.beta,
               t.gamma]
    return np.array([c for v in vectors for c in (v.x, v.y, v.z)] + [t.duration], dtype="<f8")


def evaluate(row, t, gravity=(0.0, 0.0, -9.81)):
    """The trajectory `row` (19,) at times t (scalar or array): a dict of position, velocity,
    acceleration, jerk (each (len(t), 3)), thrust (mass-normalised |a - g|, m/s^2) and body_rate
    (the body-rate magnitude the thrust direction's turning needs, |n x j| / thrust, rad/s)."""
    row = np.asarray(row, dtype=float)
    if row.shape != (COLUMNS,):
        raise ValueError("row must have shape (19,), got %s" % (row.shape,))
    t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
    p0, v0, a0, alpha, beta, gamma = (row[3 * k:3 * k + 3] for k in range(6))
    position = alpha / 120 * t**5 + beta / 24 * t**4 + gamma / 6 * t**3 + a0 / 2 * t**2 + v0 * t + p0
    velocity = alpha / 24 * t**4 + beta / 6 * t**3 + gamma / 2 * t**2 + a0 * t + v0
    acceleration = alpha / 6 * t**3 + beta / 2 * t**2 + gamma * t + a0
    jerk = alpha / 2 * t**2 + beta * t + gamma
    f = acceleration - np.asarray(gravity, dtype=float)
    thrust = np.linalg.norm(f, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = f / thrust[:, None]
        body_rate = np.linalg.norm(np.cross(n, jerk), axis=1) / thrust
    return {"position": position, "velocity": velocity, "acceleration": acceleration, "jerk": jerk,
            "thrust": thrust, "body_rate": body_rate}


def min_jerk(position, velocity, acceleration, end_position, end_velocity, end_acceleration,
             duration):
    """Rows of the minimum-jerk trajectories between fixed start and end states (the primitive the
    server's planner and Check's generated items use, all end values fixed): arrays of shape
    (N, 3) (or (3,)) for the states, (N,) (or a scalar) for the durations; returns (N, 19)."""
    p0, v0, a0, pT, vT, aT = (np.atleast_2d(np.asarray(x, dtype=float)) for x in
                              (position, velocity, acceleration, end_position, end_velocity,
                               end_acceleration))
    T = np.atleast_1d(np.asarray(duration, dtype=float))[:, None]
    n = max(len(x) for x in (p0, v0, a0, pT, vT, aT, T))
    dp = pT - p0 - v0 * T - a0 * T * T / 2
    dv = vT - v0 - a0 * T
    da = aT - a0
    T2, T3 = T * T, T * T * T
    T4, T5 = T3 * T, T3 * T2
    rows = np.empty((n, COLUMNS))
    rows[:, 0:3], rows[:, 3:6], rows[:, 6:9] = p0, v0, a0
    rows[:, 9:12] = 60 * (T2 * da - 6 * T * dv + 12 * dp) / T5
    rows[:, 12:15] = -24 * (T2 * da - 7 * T * dv + 15 * dp) / T4
    rows[:, 15:18] = 3 * (T2 * da - 8 * T * dv + 20 * dp) / T3
    rows[:, 18] = T[:, 0]
    return rows
