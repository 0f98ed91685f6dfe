"""PDCController (moved from suspension.model.fuzzy)."""

from __future__ import annotations

import numpy as np

from suspension.model.fuzzy import RULES, Membership, rule_weights

__all__ = ['PDCController']


class PDCController:
    """Parallel distributed compensation ``u = sat(sum_j h_j(x) K_j x_d)``.

    ``x_d`` is the design state: the 14 plant states, followed by the road displacement under each
    corner when the design used the road-shaping filter (18 states). Forces are saturated at
    ``force_limit_n``.
    """

    def __init__(self, gains: np.ndarray, membership: Membership | None, force_limit_n: float,
                 rules: np.ndarray = RULES, name: str = "fuzzy-hinf", design_sha256: str | None = None) -> None:
        self.gains = np.asarray(gains, dtype=float)  # (R,4,n)
        self.design_sha256 = design_sha256  # the design file these gains came from (provenance)
        self.rules = rules
        self.membership = membership
        self.force_limit_n = force_limit_n
        self.name = name
        if self.gains.ndim != 3 or self.gains.shape[1] != 4:
            raise ValueError(f"gains must have shape (rules, 4, n), got {self.gains.shape}")

    def design_state(self, obs) -> np.ndarray:
        n = self.gains.shape[2]
        return obs.x if n == 14 else np.concatenate([obs.x, obs.road_m], axis=1)

    def __call__(self, obs, car) -> np.ndarray:
        xd = self.design_state(obs)
        per_rule = np.einsum("rkn,bn->brk", self.gains, xd)  # (B,R,4)
        if self.gains.shape[0] == 1:
            u = per_rule[:, 0]
        else:
            ys = np.einsum("nij,nj->ni", car.T, obs.x[:, 0:3])
            w = rule_weights(ys - obs.x[:, 3:7], self.membership, self.rules)  # (B,R)
            u = np.einsum("br,brk->bk", w, per_rule)
        return np.clip(u, -self.force_limit_n, self.force_limit_n)


