"""How much of the actor's gradient a smoothing term is: per minibatch, the norms of the term's
gradient and of the RL loss's gradient on the actor's parameters, their ratio and their cosine,
measured before the gradient clipping (the two are summed there and clipped together).

The loss values alone cannot say whether a regulariser moves the policy (PPO's surrogate is near 0
by construction while its gradient is not); the gradient ratio can. :class:`GradientShare` only
reads gradients, so an update with it is bit for bit the update without it.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch


class GradientShare:
    """Splits each parameter's accumulated gradient into the term's part and the RL loss's part.

    Use per minibatch: :meth:`term_done` right after the term's ``backward()`` (the parameters
    then hold the term's gradient alone), then the RL loss's ``backward()`` accumulates on top; a
    hook on each parameter reads ``grad - term`` when its accumulation lands. :meth:`close`
    (called by the next :meth:`term_done` or at the end of the update) files the minibatch."""

    def __init__(self, params: Iterable[torch.nn.Parameter]) -> None:
        self.params = [p for p in params if p.requires_grad]
        self._term: dict[int, torch.Tensor] = {}
        self._sums = np.zeros(3)  # ||g_term||^2, ||g_rl||^2, <g_term, g_rl>
        self._seen = 0
        self.rows: list[tuple[float, float, float]] = []  # (|g_term|, |g_rl|, cos) per minibatch
        self._handles = [p.register_post_accumulate_grad_hook(self._hook) for p in self.params]

    def term_done(self) -> None:
        """The parameters hold the term's gradient: remember it; the next accumulation is the RL loss's."""
        self.close()
        self._term = {
            id(p): (p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p))
            for p in self.params
        }

    def _hook(self, p: torch.Tensor) -> None:
        t = self._term.get(id(p))
        if t is None or p.grad is None:
            return  # the term's own backward, or no term this minibatch
        rl = p.grad.detach() - t
        self._sums += [float((t * t).sum()), float((rl * rl).sum()), float((t * rl).sum())]
        self._seen += 1

    def close(self) -> None:
        """File the minibatch whose RL gradient has landed on every parameter (else drop it)."""
        if self._term and self._seen == len(self.params):
            tt, rr, tr = self._sums
            cos = tr / np.sqrt(tt * rr) if tt > 0 and rr > 0 else float("nan")
            self.rows.append((float(np.sqrt(tt)), float(np.sqrt(rr)), float(cos)))
        self._term = {}
        self._sums = np.zeros(3)
        self._seen = 0

    def summary(self) -> dict[str, float]:
        """The update's minibatches: median and mean of ``|g_term| / |g_rl|``, the median cosine
        and the median norms; then forgets them."""
        self.close()
        rows = np.array(self.rows, dtype=float).reshape(-1, 3)
        self.rows = []
        if not len(rows):
            return {}
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = rows[:, 0] / rows[:, 1]
        return {
            "grad_ratio_median": float(np.median(ratio)),
            "grad_ratio_mean": float(np.mean(ratio)),
            "grad_cos_median": float(np.nanmedian(rows[:, 2]))
            if np.isfinite(rows[:, 2]).any()
            else float("nan"),
            "grad_norm_term_median": float(np.median(rows[:, 0])),
            "grad_norm_rl_median": float(np.median(rows[:, 1])),
            "minibatches": float(len(rows)),
        }

    def remove(self) -> None:
        """Take the hooks off the parameters."""
        for h in self._handles:
            h.remove()
        self._handles = []
