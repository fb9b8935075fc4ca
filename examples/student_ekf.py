"""A student's EKF-SLAM filter for the CMU 16-833 homework (an example for slamviz).

The four functions of the course's skeleton, written the way a careful student would: dense
matrices, one batch update of every landmark a measurement line observes. The model is the one in
slamviz's docs/model.md:

    state       X = [x, y, theta, l1x, l1y, ..., lkx, lky]^T                      (3+2k, 1)
    motion      x += d cos(theta), y += d sin(theta), theta += alpha               u = (d, alpha)
    measurement beta = wrap(atan2(dy, dx) - theta), r = sqrt(dx^2 + dy^2)           z = (beta, r)
    noise       control_cov = R = diag(sx^2, sy^2, salpha^2) in the robot frame,
                measure_cov = Q = diag(sbeta^2, sr^2)

Load it with slamviz as a student filter; it uses numpy only.
"""

import numpy as np


def warp2pi(angle_rad):
    """Wrap an angle (a float or a numpy array of them) into [-pi, pi).

    :param angle_rad: angle(s) in radians, any value.
    :return: the same angle(s) in [-pi, pi).
    """
    return (angle_rad + np.pi) % (2.0 * np.pi) - np.pi


def init_landmarks(init_measure, init_measure_cov, init_pose, init_pose_cov):
    """Initialise landmarks from the first measurement line (docs/model.md "Landmark initialisation").

    :param init_measure: (2k, 1) [beta_1, r_1, ..., beta_k, r_k]^T.
    :param init_measure_cov: (2, 2) Q = diag(sigma_beta^2, sigma_r^2).
    :param init_pose: (3, 1) [x, y, theta]^T.
    :param init_pose_cov: (3, 3) covariance of the pose.
    :return: k (int), the number of landmarks;
             landmark (2k, 1) [l1x, l1y, ..., lkx, lky]^T;
             landmark_cov (2k, 2k), block diagonal: each 2x2 block is
             L_p P_pose L_p^T + L_z Q L_z^T, zero between landmarks (the course's run).
    """
    k = init_measure.shape[0] // 2
    x, y, theta = init_pose[:, 0]

    landmark = np.zeros((2 * k, 1))
    landmark_cov = np.zeros((2 * k, 2 * k))

    for i in range(k):
        beta = init_measure[2 * i, 0]
        r = init_measure[2 * i + 1, 0]
        phi = theta + beta  # the ray to the landmark, world frame
        c, s = np.cos(phi), np.sin(phi)

        # l = (x + r cos(theta + beta), y + r sin(theta + beta))
        landmark[2 * i, 0] = x + r * c
        landmark[2 * i + 1, 0] = y + r * s

        # L_p = d l / d pose, L_z = d l / d (beta, r)
        L_p = np.array([[1.0, 0.0, -r * s],
                        [0.0, 1.0, r * c]])
        L_z = np.array([[-r * s, c],
                        [r * c, s]])

        # first-order propagation of the pose and sensor uncertainty
        block = L_p @ init_pose_cov @ L_p.T + L_z @ init_measure_cov @ L_z.T
        landmark_cov[2 * i:2 * i + 2, 2 * i:2 * i + 2] = block

    return k, landmark, landmark_cov


def predict(X, P, control, control_cov, k):
    """EKF prediction with the control u = (d, alpha) (docs/model.md "Motion").

    :param X: (3+2k, 1) state [x, y, theta, l1x, l1y, ...]^T.
    :param P: (3+2k, 3+2k) covariance of X.
    :param control: (2, 1) [d, alpha]^T: drive d along the heading, then turn alpha.
    :param control_cov: (3, 3) R = diag(sigma_x^2, sigma_y^2, sigma_alpha^2), robot frame.
    :param k: number of landmarks.
    :return: X_pre (3+2k, 1), P_pre (3+2k, 3+2k).
    """
    n = 3 + 2 * k
    d = control[0, 0]
    alpha = control[1, 0]
    theta = X[2, 0]  # the heading before the move
    c, s = np.cos(theta), np.sin(theta)

    # mean: x += d cos(theta), y += d sin(theta), theta = warp2pi(theta + alpha); landmarks stay
    X_pre = X.copy()
    X_pre[0, 0] = X[0, 0] + d * c
    X_pre[1, 0] = X[1, 0] + d * s
    X_pre[2, 0] = warp2pi(theta + alpha)

    # G: Jacobian of the motion w.r.t. the whole state (identity outside the pose block)
    G = np.eye(n)
    G[0, 2] = -d * s
    G[1, 2] = d * c

    # R_world = Rot(theta) R Rot(theta)^T: the robot-frame noise rotated into the world
    rot = np.array([[c, -s, 0.0],
                    [s, c, 0.0],
                    [0.0, 0.0, 1.0]])
    R_world = rot @ control_cov @ rot.T

    # F maps the pose block into the full state: only the pose gets motion noise
    F = np.hstack([np.eye(3), np.zeros((3, 2 * k))])

    # P_pre = G P G^T + F^T R_world F
    P_pre = G @ P @ G.T + F.T @ R_world @ F

    return X_pre, P_pre


def update(X_pre, P_pre, measure, measure_cov, k):
    """EKF correction with a measurement line of all k landmarks, in one batch (docs/model.md "Update").

    :param X_pre: (3+2k, 1) predicted state.
    :param P_pre: (3+2k, 3+2k) predicted covariance.
    :param measure: (2k, 1) [beta_1, r_1, ..., beta_k, r_k]^T.
    :param measure_cov: (2, 2) Q = diag(sigma_beta^2, sigma_r^2) of one landmark.
    :param k: number of landmarks.
    :return: X (3+2k, 1), P (3+2k, 3+2k), corrected.
    """
    n = 3 + 2 * k
    x, y, theta = X_pre[0:3, 0]

    H = np.zeros((2 * k, n))        # stacked Jacobian of all k measurements
    z_hat = np.zeros((2 * k, 1))    # predicted measurements

    for i in range(k):
        lx = X_pre[3 + 2 * i, 0]
        ly = X_pre[3 + 2 * i + 1, 0]
        dx, dy = lx - x, ly - y
        q = dx ** 2 + dy ** 2
        sqrt_q = np.sqrt(q)

        # z_hat = (wrap(atan2(dy, dx) - theta), sqrt(q))
        z_hat[2 * i, 0] = warp2pi(np.arctan2(dy, dx) - theta)
        z_hat[2 * i + 1, 0] = sqrt_q

        # H_p: d (beta, r) / d (x, y, theta)
        H_p = np.array([[dy / q, -dx / q, -1.0],
                        [-dx / sqrt_q, -dy / sqrt_q, 0.0]])
        # H_l: d (beta, r) / d (lx, ly)
        H_l = np.array([[-dy / q, dx / q],
                        [dx / sqrt_q, dy / sqrt_q]])

        rows = slice(2 * i, 2 * i + 2)
        H[rows, 0:3] = H_p
        H[rows, 3 + 2 * i:3 + 2 * i + 2] = H_l

    # one Q per landmark on the diagonal
    Q_big = np.kron(np.eye(k), measure_cov)

    # innovation nu = z - z_hat, every bearing wrapped
    nu = measure - z_hat
    nu[0::2] = warp2pi(nu[0::2])

    # S = H P H^T + Q, K = P H^T S^-1
    S = H @ P_pre @ H.T + Q_big
    K = P_pre @ H.T @ np.linalg.inv(S)

    # X = X_pre + K nu, P = (I - K H) P_pre
    X = X_pre + K @ nu
    X[2, 0] = warp2pi(X[2, 0])
    P = (np.eye(n) - K @ H) @ P_pre

    return X, P
