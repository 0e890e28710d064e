# Proposed controller at its nominal gains (paper Table 5), without TD3 scaling.
defaults:
  - /schema/controller/rbf_mfac@_here_   # the keys and their types: sts_repro/config/controller.py
  - _self_

_target_: sts_repro.controllers.rbf_mfac.RBFMFAC
name: rbf_mfac
error_unit: deg      # unit of e1, e2, F and qdd_d; a is in error_unit/s^2 per Nm
printed_sign: false  # true: the paper's printed +k1 de1 in tau_eq (diverges)
dt_s: 0.001          # weight-law integration step
a: {hip: 100, knee: 50, ankle: 25}
k1: {hip: 230, knee: 150, ankle: 50}
k2: {hip: 175, knee: 100, ankle: 50}
k_r: {hip: 20, knee: 15, ankle: 5}
lambda_a: {hip: 130, knee: 50, ankle: 20}
eta: {hip: 0.22, knee: 0.10, ankle: 0.10}
rbf:
  width: 2.236       # Gaussian sigma (paper Table 4), in input_unit
  input_unit: null   # unit of the network inputs [q, qd, q_d, qd_d]; null = error_unit
  # Centres: null = 5 at rest, C_r = [p, 0, p, 0], p evenly from the plant's standing to
  # its seated keyframe (rest_centres in rbf_mfac.py). Or per joint 5 angles p (deg) or
  # 5 full [q, qd, q_d, qd_d] (deg, deg/s), e.g. hip: [0, 20, 40, 60, 80].
  centres_deg: null
  init_weight_std: 0.01  # initial weights ~ N(0, std^2), units of F
  seed: 0
