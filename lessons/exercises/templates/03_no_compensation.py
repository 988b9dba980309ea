"""Lesson 3 exercise: tracking without force compensation, Eq. (26) with F̂ = 0.

Write the control law between the YOUR PART lines; everything else is given. Try it, then grade it:

    mm-lab run --controller THIS_FILE.py --trajectory hold --duration 10
    mm-lab grade THIS_FILE.py --lesson 3

`obs` holds the state, the reference, the gains and the model (README: Write your own controller):
obs.M_x, obs.C_x, obs.G_x (Eq. (22)), obs.K, obs.lam, obs.J_e, ... as numpy arrays, SI units.
"""

import numpy as np

name = "my Eq. (26) without F_hat"


def control(obs):
    # Tracking errors, reference velocity and filtered error, Eqs. (23)-(25) (given):
    e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot
    X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot
    s = X_dot_r - obs.X_dot

    # ---- YOUR PART: Eq. (26) with F_hat = 0 ---------------------------------------------------
    # tau_x = M_x X_ddot_r + C_x X_dot_r + G_x + K s   (4 task-space forces; K is a diagonal)
    tau_x = np.zeros(4)  # replace
    # ---- end of your part -----------------------------------------------------------------------

    return {"tau": obs.J_e.T @ tau_x}  # tau = J_e^T tau_x, the four motor torques
