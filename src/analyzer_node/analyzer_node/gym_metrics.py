"""The metrics of a Gymnasium plant's episodes, defined once, no rclpy: the return, the
smoothness score as the field's benchmark code computes it (ASAP, PAVE, DAMPER), CAPS's
normalised score beside it, mean ``|du|`` and ``|d2u|``, the action variance, each on the command
the plant applies (the applied command clipped to the action space), and the fraction clipped.

ASAP's score of one episode of ``T`` steps and action axis ``j`` (f_s = 1, no 1/T on the FFT):
``X_k = |FFT(a_j)_k|``, ``k = 0 .. floor(T/2) - 1``, ``f_k = k / T``, ``Sm_j = 2/T sum_k f_k X_k``,
the episode's score the mean over the axes. ``A cos(2 pi k t / T)`` (``0 < k < T/2``) scores
``A k / T``; white noise of std ``s`` scores ``s sqrt(pi) n (n - 1) / (2 T^1.5)`` on average
(``n = floor(T/2)``; each ``|X_k|``, k > 0, is Rayleigh with mean ``s sqrt(pi T) / 2``).

>>> t = np.arange(200)
>>> round(float(asap_smoothness(np.cos(2 * np.pi * 5 * t / 200)[:, None])), 12)
0.025
"""

from __future__ import annotations

from typing import Any

import numpy as np

from analyzer_node.metrics import caps_smoothness, mean_abs_du


def asap_smoothness(actions: np.ndarray) -> float:
    """ASAP/PAVE's smoothness score of one episode's actions ``(T, m)`` (see the module)."""
    a = np.asarray(actions, dtype=float)
    a = a.reshape(len(a), -1)
    t = len(a)
    n = t // 2
    if n == 0:
        return float("nan")
    x = np.abs(np.fft.fft(a, axis=0))[:n]  # (n, m), unnormalised
    f = np.arange(n, dtype=float) / t
    return float((2.0 / t * (f[:, None] * x).sum(axis=0)).mean())


def white_noise_asap(std: float, t: int) -> float:
    """The mean ASAP score of white noise of std ``std`` over ``t`` steps (the module's closed form)."""
    n = t // 2
    return float(std * np.sqrt(np.pi) * n * (n - 1) / (2.0 * t**1.5))


def applied(u_app: np.ndarray, low: Any, high: Any) -> tuple[np.ndarray, float]:
    """The command the plant applies (``u_app`` clipped to ``[low, high]``) and the fraction of
    its values the clip changed."""
    u = np.asarray(u_app, dtype=float)
    clipped = np.clip(u, low, high)
    return clipped, float(np.mean(clipped != u)) if u.size else 0.0


def episode_metrics(rewards: np.ndarray, u_app: np.ndarray, low: Any, high: Any) -> dict[str, float]:
    """One episode's metrics (:data:`GYM_METRICS`): return and length from the rewards, the rest
    on the applied command clipped to the action space ``[low, high]``."""
    a, frac = applied(u_app, low, high)
    a = a.reshape(len(a), -1)
    batch = a[None]
    short = len(a) < 3
    return {
        "return": float(np.sum(rewards)),
        "length": float(len(rewards)),
        "smoothness": asap_smoothness(a) if len(a) >= 2 else float("nan"),
        "smoothness_caps": float(caps_smoothness(batch)[0]) if len(a) >= 2 else float("nan"),
        "mean_abs_du": float(mean_abs_du(batch, 1)[0]) if len(a) >= 2 else float("nan"),
        "mean_abs_d2u": float(mean_abs_du(batch, 2)[0]) if not short else float("nan"),
        "action_variance": float(a.var(axis=0).mean()) if len(a) else float("nan"),
        "clipped_fraction": frac,
    }


#: The metrics of :func:`episode_metrics`, in report order, with what each is.
GYM_METRICS = {
    "return": "episode return (the env's reward summed)",
    "length": "steps",
    "smoothness": "Sm, ASAP/PAVE's score (unnormalised |FFT|, f_s = 1), lower is smoother",
    "smoothness_caps": "Sm, CAPS-normalised (M_k = 2|X_k|/T)",
    "mean_abs_du": "mean |u_t+1 - u_t|",
    "mean_abs_d2u": "mean |u_t+1 - 2 u_t + u_t-1|",
    "action_variance": "variance of the applied command over the episode, mean over axes",
    "clipped_fraction": "fraction of command values the action space clipped",
}
