"""Lesson 7 exercise: force and parameter estimation, Theorem 3 (Eqs. (43)-(45)).

Write the adaptive law between the YOUR PART lines; everything else is given. Try it, then grade it:

    mm-lab run --controller THIS_FILE.py --duration 10
    mm-lab grade THIS_FILE.py --lesson 7

The controller's state is [F_hat (2), psi_hat (8)] (n_states = 10); psi_hat is in the order
m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2 and starts at 0 (the paper's Psi_hat(0)) unless the
scenario sets psi_hat0. obs.regressor(X_dot_r, X_ddot_r) gives Y (4 x 8) with
Y psi = M_x(psi) X_ddot_r + C_x(psi) X_dot_r + G_x(psi) for any psi (Property 6).
"""

import numpy as np

name = "my adaptive controller (Theorem 3)"
n_states = 10  # F_hat (2), psi_hat (8)


def initial_state(scenario):
    psi_hat0 = np.zeros(8) if scenario.psi_hat0 is None else np.asarray(scenario.psi_hat0)
    return np.concatenate([np.zeros(2), psi_hat0])


def control(obs):
    # Tracking errors, reference velocity and filtered error, Eqs. (23)-(25) (given):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot
    s = X_dot_r - obs.X_dot
    F_hat, psi_hat = obs.state[:2], obs.state[2:]
    Y = obs.regressor(X_dot_r, X_ddot_r)

    # ---- YOUR PART: Eqs. (43)-(45) --------------------------------------------------------------
    # tau_x = Y psi_hat + K s - E_x F_hat          (43)
    # dF_hat/dt = -K_f^-1 E_x^T s                  (44)
    # dpsi_hat/dt = K_u^-1 Y^T s                   (45)
    tau_x = obs.K * s  # replace
    F_hat_dot = np.zeros(2)  # replace
    psi_hat_dot = np.zeros(8)  # replace
    # ---- end of your part -----------------------------------------------------------------------

    state_dot = np.concatenate([F_hat_dot, psi_hat_dot])
    return {"tau": obs.J_e.T @ tau_x, "state_dot": state_dot, "F_hat": F_hat, "psi_hat": psi_hat}
