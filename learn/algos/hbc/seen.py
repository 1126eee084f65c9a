"""Which skills a hierarchical learner was trained on, kept with its weights, so its planner never picks another.

Skill indices come from a sidecar: a discovery run's clusters (merged ones leave gaps) or the
expert's phases, and the ``where`` filter of a data set can drop every step of one. A planner
built for ``K`` skills has a logit for each, and a skill whose steps it never saw has a policy
that was never trained. ``SeenSkills`` marks every skill a training batch holds (a buffer:
saved in the checkpoint and loaded with it) and masks the logits of the others at acting.
"""

from __future__ import annotations

import torch
from torch import nn


class SeenSkills(nn.Module):
    def __init__(self, skills: int) -> None:
        super().__init__()
        self.register_buffer("seen", torch.zeros(skills, dtype=torch.bool))

    def note(self, skill: torch.Tensor) -> None:
        """Mark the skills of a training batch (``skill``: its labels)."""
        self.seen[skill.long().unique()] = True

    def pick(self, logits: torch.Tensor) -> torch.Tensor:
        """The most likely skill (N,) among those seen; a model never trained picks from every skill."""
        if not bool(self.seen.any()):
            return logits.argmax(-1)
        return logits.masked_fill(~self.seen, float("-inf")).argmax(-1)
