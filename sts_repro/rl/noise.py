"""Exploration noise of the agent group: additive Gaussian with MATLAB's std decay.

The decay is MATLAB's rule :math:`\\sigma_{k+1} = \\max(\\sigma_{\\min}, \\sigma_k (1 - d))`
per agent step (the paper is silent; ``conf/td3``, ``exploration``), each seed's draws from
its own generator (:class:`~sts_repro.rl.seeds.SeedStreams`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule

from sts_repro.rl.networks import ACTION_KEY, TD3ConfigError
from sts_repro.rl.seeds import seedwise_standard_normal


class DecayingGaussianNoise(AdditiveGaussianModule):
    """Additive Gaussian exploration with MATLAB's multiplicative std decay.

    :math:`a = \\mathrm{clip}(\\mu(s) + \\sigma_k \\epsilon, -1, 1)`, :math:`\\epsilon \\sim
    \\mathcal{N}(0, I)`, and after each agent step :math:`\\sigma_{k+1} = \\max(\\sigma_{\\min},
    \\sigma_k (1 - d))` (MATLAB ``GaussianActionNoise``: ``StandardDeviationDecayRate``,
    ``StandardDeviationMin``). TorchRL's :meth:`AdditiveGaussianModule.step` anneals
    linearly instead, so :meth:`step` is replaced (and the projection onto the action
    box is a clamp). :math:`\\epsilon` of each seed's agents comes from that seed's
    generator (``generators``, one per seed, in agent-block order), not from torch's
    global one. The seeds of a group share :math:`\\sigma_k`: they take their agent steps
    in lockstep.
    """

    def __init__(
        self,
        spec: Bounded,
        sigma_init: float,
        decay_rate: float,
        sigma_min: float = 0.0,
        *,
        generators: Sequence[torch.Generator],
        action_key=ACTION_KEY,
    ) -> None:
        if not 0.0 <= decay_rate < 1.0:
            raise TD3ConfigError(f"td3.exploration.decay_rate must be in [0, 1), got {decay_rate}")
        if not 0.0 <= sigma_min <= sigma_init:
            raise TD3ConfigError(
                f"td3.exploration: need 0 <= sigma_min <= sigma ({sigma_min} vs {sigma_init})"
            )
        super().__init__(
            spec=spec,
            sigma_init=float(sigma_init),
            sigma_end=float(sigma_min),
            annealing_num_steps=1,
            action_key=action_key,
        )
        self.decay_rate = float(decay_rate)
        self.generators = list(generators)
        self._low = float(spec.space.low.min())
        self._high = float(spec.space.high.max())
        if not (
            torch.all(spec.space.low == self._low) and torch.all(spec.space.high == self._high)
        ):
            raise TD3ConfigError(
                "exploration noise needs the same bounds on every action component"
            )
        # float64: 50,000 float32 products drift ~1e-5 relative from (1-d)^n. The action
        # stays float32 (a 0-dim tensor does not promote it).
        self.register_buffer("sigma", self.sigma.double())

    def add_noise(self, action: torch.Tensor) -> torch.Tensor:
        """:math:`\\mathrm{clip}(a + \\sigma \\epsilon, -1, 1)` on a bare action tensor."""
        # The parent's law; the action box is [-1, 1]^3, so its projection is a clamp (the
        # generic spec projection first tests membership, which costs more than the actor
        # itself at batch size 1).
        epsilon = seedwise_standard_normal(action.shape, self.generators, action.dtype)
        noisy = action + self.sigma * epsilon
        return noisy.clamp_(self._low, self._high)

    def _add_noise(self, action: torch.Tensor) -> torch.Tensor:
        return self.add_noise(action)

    def step(self, frames: int = 1) -> None:
        """Apply ``n = frames`` agent steps of decay.

        :math:`\\sigma \\leftarrow \\max(\\sigma_{\\min}, \\sigma (1-d)^{n})`
        """
        # Python floats are IEEE doubles like the buffer: same values, no tensor op per step.
        sigma = max(
            float(self.sigma_end), float(self.sigma) * (1.0 - self.decay_rate) ** int(frames)
        )
        self.sigma.fill_(sigma)
