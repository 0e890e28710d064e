"""Sit-to-stand joint references: sources, the paper's processing, phases and the artifact.

- :mod:`~sts_repro.reference.trajectory`: the ``Reference`` every controller tracks.
- :mod:`~sts_repro.reference.mot`: the OpenSim ``.mot`` file format.
- :mod:`~sts_repro.reference.opensim`: an OpenSim recording's angles in the model's signs.
- :mod:`~sts_repro.reference.rises`: every rise of a recording, each from a seated start.
- :mod:`~sts_repro.reference.synthetic`: the default parametric, balance-solved cycle.
- :mod:`~sts_repro.reference.processing`: 6 Hz zero-phase low-pass, 10 s, 1 kHz.
- :mod:`~sts_repro.reference.phases`: the five phases labelled from the kinematics.
- :mod:`~sts_repro.reference.io`: ``reference.npz`` save/load, ``ReferenceDataError``.

``run(cfg)`` of ``make reference`` is :mod:`sts_repro.stages.reference`. Only the light
modules are imported here.
"""

from sts_repro.reference.io import (
    ReferenceDataError,
    load_reference,
    load_reference_meta,
    save_reference,
)
from sts_repro.reference.trajectory import FORMAT_VERSION, PHASES, Reference

__all__ = [
    "FORMAT_VERSION",
    "PHASES",
    "Reference",
    "ReferenceDataError",
    "load_reference",
    "load_reference_meta",
    "save_reference",
]
