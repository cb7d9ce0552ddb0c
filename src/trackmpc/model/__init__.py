"""The paper's equations, written once: the vehicle (Table 1), ICR kinematics (Eqs. 3-4), the
slip map (Eq. 5), curvature feed-forward (Eqs. 6-10) and the actuator limits (Eqs. 1-2, 23-25)."""
