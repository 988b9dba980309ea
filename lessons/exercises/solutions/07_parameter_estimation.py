"""Lesson 7 solution: force and parameter estimation, Theorem 3, Eqs. (43)-(45)."""

import numpy as np

name = "my adaptive controller (Theorem 3)"
n_states = 10  # F_hat (2), then psi_hat (8) in the order m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2


def initial_state(scenario):
    psi_hat0 = np.zeros(8) if scenario.psi_hat0 is None else np.asarray(scenario.psi_hat0)
    return np.concatenate([np.zeros(2), psi_hat0])


def control(obs):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot  # Eq. (23)
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot  # Eq. (24)
    s = X_dot_r - obs.X_dot  # Eq. (25)
    F_hat, psi_hat = obs.state[:2], obs.state[2:]
    Y = obs.regressor(X_dot_r, X_ddot_r)  # Y psi = M_x X_ddot_r + C_x X_dot_r + G_x (Property 6)
    tau_x = Y @ psi_hat + obs.K * s - obs.E_x @ F_hat  # Eq. (43)
    F_hat_dot = -(obs.E_x.T @ s) / obs.Kf  # Eq. (44)
    psi_hat_dot = (Y.T @ s) / obs.Ku  # Eq. (45)
    state_dot = np.concatenate([F_hat_dot, psi_hat_dot])
    return {"tau": obs.J_e.T @ tau_x, "state_dot": state_dot, "F_hat": F_hat, "psi_hat": psi_hat}
