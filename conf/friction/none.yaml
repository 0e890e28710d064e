# No joint friction beyond the hinges' own damping (plant.joints.damping_nms_per_rad).
defaults:
  - /schema/friction@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - _self_

coulomb_nm: {hip: 0.0, knee: 0.0, ankle: 0.0}            # MuJoCo frictionloss, Nm
viscous_nms_per_rad: {hip: 0.0, knee: 0.0, ankle: 0.0}   # added to the hinge damping
