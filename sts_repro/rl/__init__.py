"""The TD3 supervisory gain scheduler (paper Sec. 3.4), trained with TorchRL.

- :mod:`sts_repro.rl.networks`: the per-agent MLPs of an agent group (torch for training,
  numpy for inference), the group's keys and specs;
- :mod:`sts_repro.rl.noise`: the exploration noise;
- :mod:`sts_repro.rl.td3_loss`: TorchRL's ``TD3Loss`` for a group of several seeds, both
  critics in one forward, and the fused ``SoftUpdate``;
- :mod:`sts_repro.rl.agent_group`: the three agents (hip, knee, ankle) of every seed as one
  TorchRL ``("agents",)`` group: one TD3 update of all seeds, each seed's slice of it;
- :mod:`sts_repro.rl.agents`: building that group from the ``td3`` config (actors, twin
  critics, exploration, loss, Adam, ``SoftUpdate``);
- :mod:`sts_repro.rl.seeds`: each seed's random streams;
- :mod:`sts_repro.rl.env`: the TorchRL env around the dm-control ``SitToStand`` task with
  the RBF-MFAC controller inside (observation Eq. 25, actions Eqs. 26-29, reward Eq. 30);
- :mod:`sts_repro.rl.replay`: the training loop's array fast path (the seeds' replay
  storage, exploration actor on arrays);
- :mod:`sts_repro.rl.checkpoint`: the run's progress, checkpoints, config fingerprint and
  the saved policy;
- :mod:`sts_repro.rl.training`: the training loop of all seeds at once and the training
  curve;
- :mod:`sts_repro.rl.policy`: loading a trained actor (``weights_only``) and the 50 Hz
  gain scheduler of the evaluation.

Submodules are imported on use (torch and torchrl are heavy), e.g.
``from sts_repro.rl.training import train``; the train stage that writes the artifacts
is :mod:`sts_repro.stages.train`.
"""
