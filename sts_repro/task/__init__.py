"""The sit-to-stand task: a dm-control Physics with named accessors, the 1 kHz closed
loop that runs a low-level controller at the physics rate, and the ``SitToStand`` Task.

One code path serves evaluation, the disturbance sweep and the RL environment: a
``dm_control.rl.control.Environment`` whose physics steps through
:class:`~sts_repro.task.closed_loop.ClosedLoop`. dm-control's own substepping
(``n_sub_steps``) runs in C with ``ctrl`` and ``qfrc_applied`` frozen, so
:meth:`~sts_repro.task.physics.SitToStandPhysics.step` hands each tick to the loop.

The modules, each one concept, from the top down:

- :mod:`~sts_repro.task.sit_to_stand`: the Task (:class:`SitToStand`,
  :func:`make_environment`, the start check);
- :mod:`~sts_repro.task.closed_loop`: the closed loop (:class:`ClosedLoop`), and
  :mod:`~sts_repro.task.tick`, the compiled kernels of its tick;
- :mod:`~sts_repro.task.physics`: the plant (:class:`SitToStandPhysics`) and the model
  terms of the model-based controllers;
- :mod:`~sts_repro.task.human`: the human's servos and the helping human;
- :mod:`~sts_repro.task.sensing`, :mod:`~sts_repro.task.actuation`,
  :mod:`~sts_repro.task.disturbance`: the uncertainty models the loop runs, and
  :mod:`~sts_repro.task.levels`, the check of their levels.

The uncertainty models of the plant (docs/uncertainty.md), each neutral by
default and each a config group (``conf/<group>/``) that
:meth:`SitToStandPhysics.from_config` reads from the stage's config:

- ``controller_model``: what a model-based controller knows of the plant, by default the
  nominal subject's own MuJoCo model (:attr:`SitToStandPhysics.controller_model`);
- ``friction``: Coulomb (``frictionloss``) and viscous (``damping``) friction of the six
  actuated hinges, in the MJCF model (:func:`sts_repro.model.builder.build_model`);
- ``sensing`` (:class:`~sts_repro.task.sensing.Sensing`): encoder quantisation, velocity
  by a filtered finite difference, additive noise; what every controller sees is the
  sensed state;
- ``actuation`` (:class:`~sts_repro.task.actuation.Actuation`): a command delay of whole
  ticks and a first-order torque bandwidth;
- ``human`` (:class:`~sts_repro.task.human.HumanAssist`): the person supplies a fraction
  of the reference's inverse-dynamics torque, delayed, as a joint torque no controller
  models.

Sensing, actuation and the human run inside the 1 kHz loop as compiled kernels
(:mod:`sts_repro.task.tick`); at their neutral levels the loop runs the kernels it ran
before them.
"""

from sts_repro.task.closed_loop import ClosedLoop
from sts_repro.task.disturbance import Disturbance
from sts_repro.task.physics import SitToStandPhysics
from sts_repro.task.sit_to_stand import SitToStand, make_environment

__all__ = [
    "ClosedLoop",
    "Disturbance",
    "SitToStand",
    "SitToStandPhysics",
    "make_environment",
]
