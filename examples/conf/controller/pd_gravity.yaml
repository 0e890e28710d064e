# PD with gravity compensation from the nominal model (examples/pd_gravity.py):
# tau = Kp e + Kd de + g(q), e = q_ref - q. Table 6's PID gains without the integral: the
# gravity term does what the integrator did. Each key is a constructor argument.
_target_: pd_gravity.PDGravity
name: pd_gravity
error_unit: deg                       # gains are Nm/deg and Nm/(deg/s)
kp: {hip: 300, knee: 150, ankle: 100}
kd: {hip: 20, knee: 15, ankle: 10}
