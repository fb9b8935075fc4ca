"""A textbook dense EKF-SLAM written straight from docs/model.md, to check the block engine against.

Full (3+2k)x(3+2k) G, full H, inv(S), (I - K H) P: slow, obvious, independent of slamviz.engine.
"""

from __future__ import annotations

import numpy as np


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def dense_predict(x, P, d, alpha, R):
    n = len(x)
    theta = x[2]
    G = np.eye(n)
    G[0, 2] = -d * np.sin(theta)
    G[1, 2] = d * np.cos(theta)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    F = np.zeros((n, 3))
    F[:3, :3] = np.eye(3)
    x = x.copy()
    x[0] += d * c
    x[1] += d * s
    x[2] = _wrap(x[2] + alpha)
    P = G @ P @ G.T + F @ rot @ R @ rot.T @ F.T
    return x, P


def dense_linearisation(x, slots, zs):
    """Full H (2m x n) and the innovation for landmarks at x[slots[i]:slots[i]+2] measured as zs[i] = (beta, r)."""
    n, m = len(x), len(slots)
    H = np.zeros((2 * m, n))
    nu = np.zeros(2 * m)
    for i, (s, z) in enumerate(zip(slots, zs)):
        dx, dy = x[s] - x[0], x[s + 1] - x[1]
        q = dx * dx + dy * dy
        r = np.sqrt(q)
        H[2 * i, [0, 1, 2, s, s + 1]] = [dy / q, -dx / q, -1, -dy / q, dx / q]
        H[2 * i + 1, [0, 1, 2, s, s + 1]] = [-dx / r, -dy / r, 0, dx / r, dy / r]
        nu[2 * i] = _wrap(z[0] - _wrap(np.arctan2(dy, dx) - x[2]))
        nu[2 * i + 1] = z[1] - r
    return H, nu


def dense_update(x, P, slots, zs, Q):
    """One stacked update (``dense_linearisation``), P as (I - K H) P."""
    H, nu = dense_linearisation(x, slots, zs)
    S = H @ P @ H.T + np.kron(np.eye(len(slots)), Q)
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ nu
    x[2] = _wrap(x[2])
    P = (np.eye(len(x)) - K @ H) @ P
    return x, P


def dense_compose(x, P, delta, Sigma):
    """Relative-pose odometry: pose (+) delta, full G and the noise mapped by d pose'/d delta."""
    n = len(x)
    theta = x[2]
    c, s = np.cos(theta), np.sin(theta)
    dx, dy, dtheta = delta
    G = np.eye(n)
    G[0, 2] = -s * dx - c * dy
    G[1, 2] = c * dx - s * dy
    V = np.zeros((n, 3))  # d state' / d delta: the rotation into the world frame, on the pose rows
    V[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    x = x.copy()
    x[0] += c * dx - s * dy
    x[1] += s * dx + c * dy
    x[2] = _wrap(x[2] + dtheta)
    return x, G @ P @ G.T + V @ Sigma @ V.T


def dense_point_update(x, P, slots, zs, Qs):
    """One stacked update with landmarks seen at zs[i] = Rot(theta)^T (l - t) with noise Qs[i]."""
    n, m = len(x), len(slots)
    c, s = np.cos(x[2]), np.sin(x[2])
    H = np.zeros((2 * m, n))
    nu = np.zeros(2 * m)
    Q = np.zeros((2 * m, 2 * m))
    for i, (slot, z) in enumerate(zip(slots, zs)):
        dx, dy = x[slot] - x[0], x[slot + 1] - x[1]
        z_hat = np.array([c * dx + s * dy, -s * dx + c * dy])
        H[2 * i, [0, 1, 2, slot, slot + 1]] = [-c, -s, -s * dx + c * dy, c, s]
        H[2 * i + 1, [0, 1, 2, slot, slot + 1]] = [s, -c, -c * dx - s * dy, -s, c]
        nu[2 * i : 2 * i + 2] = np.asarray(z) - z_hat
        Q[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = Qs[i]
    S = H @ P @ H.T + Q
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ nu
    x[2] = _wrap(x[2])
    return x, (np.eye(n) - K @ H) @ P
