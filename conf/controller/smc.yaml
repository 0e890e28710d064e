# SMC benchmark, paper Table 6 and Sec. 4: s = de + lam e (e = q - q_ref),
# u = u_eq - k sat(s / phi), u_eq = M (qdd_ref - lam de) + b from the plant's
# symmetric closed-loop tree model (no seat contact).
defaults:
  - /schema/controller/smc@_here_   # the keys and their types: sts_repro/config/controller.py
  - _self_

_target_: sts_repro.controllers.smc.SMC
name: smc
error_unit: deg   # unit of s; phi is in error_unit/s
lam: {hip: 3, knee: 5, ankle: 8}
k: {hip: 30, knee: 20, ankle: 10}
phi: {hip: 0.17, knee: 0.17, ankle: 0.15}
