# PID benchmark, paper Table 6: u = Kp e + Ki int(e) + Kd de, e = q_ref - q.
defaults:
  - /schema/controller/pid@_here_   # the keys and their types: sts_repro/config/controller.py
  - _self_

_target_: sts_repro.controllers.pid.PID
name: pid
# The paper does not say in which unit its gains act; in radians they cannot hold the
# body (docs/reproduction-notes.md, "Units of the gains").
error_unit: deg        # gains are Nm/deg, Nm/(deg s), Nm/(deg/s)
dt_s: 0.001            # control period for the integrator
anti_windup: clamping  # conditional integration at the torque limit; "none" disables it
kp: {hip: 300, knee: 150, ankle: 100}
ki: {hip: 60, knee: 25, ankle: 20}
kd: {hip: 20, knee: 15, ankle: 10}
