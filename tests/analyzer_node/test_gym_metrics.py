"""The Gymnasium tasks' metrics on closed forms: ASAP's smoothness score of a cosine and of white
noise, its relation to the CAPS-normalised score, the clip to the action space."""

from __future__ import annotations

import numpy as np
import pytest

from analyzer_node.gym_metrics import applied, asap_smoothness, episode_metrics, white_noise_asap
from analyzer_node.metrics import caps_smoothness


@pytest.mark.parametrize("t", [200, 201, 1000, 37])
@pytest.mark.parametrize("k", [1, 3, 10])
def test_a_cosine_scores_a_k_over_t(t: int, k: int) -> None:
    steps = np.arange(t)
    a = 1.7 * np.cos(2 * np.pi * k * steps / t)
    assert asap_smoothness(a[:, None]) == pytest.approx(1.7 * k / t, rel=1e-12)
    # two axes: the mean over them; a constant axis scores 0
    both = np.column_stack([a, np.full(t, 0.3)])
    assert asap_smoothness(both) == pytest.approx(1.7 * k / t / 2, rel=1e-12)


def test_the_nyquist_alternation_and_a_constant_score_zero() -> None:
    assert asap_smoothness(np.ones((100, 2))) == pytest.approx(0.0, abs=1e-15)
    assert asap_smoothness(((-1.0) ** np.arange(100))[:, None]) == pytest.approx(0.0, abs=1e-13)


@pytest.mark.parametrize("t", [50, 200, 1000])
def test_white_noise_meets_its_closed_form(t: int) -> None:
    rng = np.random.default_rng(7)
    std, episodes = 0.4, 4000
    scores = np.array([asap_smoothness(std * rng.standard_normal((t, 1))) for _ in range(episodes)])
    se = scores.std(ddof=1) / np.sqrt(episodes)
    assert abs(scores.mean() - white_noise_asap(std, t)) < 4 * se


def test_relation_to_the_caps_normalised_score() -> None:
    """Sm_ASAP = Sm_CAPS * n / 2 for one episode (n = floor(T/2), the bins both count)."""
    rng = np.random.default_rng(3)
    for t in (200, 333):
        a = rng.standard_normal((t, 3))
        assert asap_smoothness(a) == pytest.approx(
            float(caps_smoothness(a[None])[0]) * (t // 2) / 2, rel=1e-12
        )


def test_metrics_are_on_the_applied_clipped_command() -> None:
    u = np.array([[0.5], [3.0], [-2.5], [1.0]])
    clipped, frac = applied(u, [-2.0], [2.0])
    assert clipped.ravel().tolist() == [0.5, 2.0, -2.0, 1.0] and frac == 0.5
    m = episode_metrics(np.array([1.0, 2.0, -0.5, 0.25]), u, [-2.0], [2.0])
    assert m["return"] == 2.75 and m["length"] == 4 and m["clipped_fraction"] == 0.5
    assert m["mean_abs_du"] == pytest.approx(np.mean([1.5, 4.0, 3.0]))
    assert m["smoothness"] == pytest.approx(asap_smoothness(clipped))
