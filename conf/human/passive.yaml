# A passive person: the exoskeleton (and the human's own trunk servo) do all the work.
defaults:
  - /schema/human@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - _self_

assist_fraction: 0.0   # share of the reference's inverse-dynamics joint torque, 0-1
delay_ms: 100.0        # neuromuscular delay (sources: conf/human/assist_25.yaml); unused when passive
