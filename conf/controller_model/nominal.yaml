# What the model-based controllers (SMC's equivalent control, LQR's design inertia) know
# of the plant: the nominal subject with the default segment table (controller_model.plant
# is conf/plant/default.yaml: 75 kg, 1.75 m, Winter's table), as its own MuJoCo model and
# data built by the same builder, evaluated at the measured state every tick. Of
# controller_model.plant only the person is read, `subject` and `segments`
# (controller_model.plant.subject.mass_kg=80 changes the model); the exoskeleton it
# wears (geometry, links, joints, limits, physics) is always the plant's, with no
# friction and no helping human: the controllers do not know those. A subject other than
# the nominal one is then a model mismatch: `plant.subject.mass_kg=95` changes the plant,
# not this model.
defaults:
  - /schema/controller_model@_here_   # the keys and their types: sts_repro/config/uncertainty_models.py
  - /plant@plant: default             # the nominal person: conf/plant/default.yaml
  - _self_

source: nominal
