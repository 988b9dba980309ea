"""Lesson 5 exercise: sensorless force estimation, Theorem 2 (Eqs. (33)-(34)).

Write the estimator and its use between the YOUR PART lines; everything else is given. Try it, then
grade it:

    mm-lab run --controller THIS_FILE.py --duration 10
    mm-lab grade THIS_FILE.py --lesson 5

The controller's own state is the force estimate F_hat (n_states = 2): obs.state is F_hat now, and
the simulator integrates the state_dot you return with RK4, together with the robot.
"""

import numpy as np

name = "my force estimator (Theorem 2)"
n_states = 2  # F_hat


def control(obs):
    # Tracking errors, reference velocity and filtered error, Eqs. (23)-(25) (given):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot
    s = X_dot_r - obs.X_dot
    F_hat = obs.state

    # ---- YOUR PART: Eqs. (33)-(34) --------------------------------------------------------------
    # tau_x = M_x X_ddot_r + C_x X_dot_r + G_x + K s - E_x F_hat     (33)
    # dF_hat/dt = -K_f^-1 E_x^T s                                    (34), obs.E_x = [I_2; 0]
    tau_x = obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r + obs.G_x + obs.K * s  # add the force term
    F_hat_dot = np.zeros(2)  # replace
    # ---- end of your part -----------------------------------------------------------------------

    return {"tau": obs.J_e.T @ tau_x, "state_dot": F_hat_dot, "F_hat": F_hat}
