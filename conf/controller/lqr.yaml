# LQR benchmark, paper Table 6: per joint, x = [e, de], J e'' = u, u = -K x,
# K from the Riccati equation with Q = diag(q_pos, q_vel), R = r.
defaults:
  - /schema/controller/lqr@_here_   # the keys and their types: sts_repro/config/controller.py
  - _self_

_target_: sts_repro.controllers.lqr.LQR
name: lqr
error_unit: deg          # the unit of e and de the weights act on
design: continuous       # or "discrete" (ZOH model at dt_s)
dt_s: 0.001
# Keyframe (or {hip, knee, ankle[, trunk]} in deg) whose closed-loop inertia J is used: the
# rigid-body model with the trunk locked at that lumbar angle, without the human's servo.
design_posture: seated
q_pos: {hip: 4000, knee: 2000, ankle: 1000}
q_vel: {hip: 50, knee: 50, ankle: 15}
r: {hip: 0.01, knee: 0.01, ankle: 0.1}
