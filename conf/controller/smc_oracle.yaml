# SMC whose model is the plant itself at its true state (model_source: plant), whatever
# the controller_model group says: the upper bound of the nominal-model `smc`. The gains
# are smc.yaml's.
defaults:
  - smc
  - /schema/controller/smc_oracle@_here_   # smc's keys and model_source: sts_repro/config/controller.py
  - _self_

name: smc_oracle
model_source: plant
