"""Lesson 5 solution: sensorless force estimation, Theorem 2, Eqs. (33)-(34)."""

name = "my force estimator (Theorem 2)"
n_states = 2  # the force estimate F_hat


def control(obs):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot  # Eq. (23)
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot  # Eq. (24)
    s = X_dot_r - obs.X_dot  # Eq. (25)
    F_hat = obs.state
    tau_x = obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r + obs.G_x + obs.K * s - obs.E_x @ F_hat  # Eq. (33)
    F_hat_dot = -(obs.E_x.T @ s) / obs.Kf  # Eq. (34)
    return {"tau": obs.J_e.T @ tau_x, "state_dot": F_hat_dot, "F_hat": F_hat}
