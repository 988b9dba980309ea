"""Lesson 3 solution: the control law (26) without force compensation (F_hat = 0)."""

name = "no compensation (Eq. (26), F_hat = 0)"


def control(obs):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot  # Eq. (23)
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot  # Eq. (24)
    s = X_dot_r - obs.X_dot  # Eq. (25)
    tau_x = obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r + obs.G_x + obs.K * s  # Eq. (26) with F_hat = 0
    return {"tau": obs.J_e.T @ tau_x}
