"""ASAP's and L2C2's terms and the gradient share on toy cases (policy_training.smoothing,
policy_training.grad_share), and a short training of each that serves a plain SB3 policy."""

import json

import numpy as np
import pytest
import torch

from policy_training.grad_share import GradientShare
from policy_training.smoothing import asap_terms, gaussian_hellinger_sq, l2c2_eps, l2c2_term


def _linear(w: torch.Tensor):
    return lambda s: s @ w


def test_asap_terms_are_half_mse_and_each_trains_only_its_own_side():
    """L_S moves the actor towards the stopped prediction, L_P the head towards the stopped
    action; each is 0.5 MSE over samples and axes (ASAP's code)."""
    w_pi = torch.tensor([[1.0, 0.0], [0.0, 2.0]], requires_grad=True)
    w_p = torch.tensor([[0.5, 0.0], [0.0, 1.0]], requires_grad=True)
    s_prev, s = torch.tensor([[1.0, 1.0], [2.0, 0.0]]), torch.tensor([[1.0, 2.0], [0.0, 1.0]])
    ls, lp = asap_terms(_linear(w_pi), _linear(w_p), s_prev, s)
    a, a_hat = (s @ w_pi).detach(), (s_prev @ w_p).detach()
    expected = float((0.5 * (a - a_hat) ** 2).mean())
    assert ls.item() == pytest.approx(expected) and lp.item() == pytest.approx(expected)
    (g_pi_s,) = torch.autograd.grad(ls, [w_pi], retain_graph=True)
    assert torch.autograd.grad(ls, [w_p], allow_unused=True)[0] is None
    assert torch.autograd.grad(lp, [w_pi], allow_unused=True)[0] is None
    assert torch.allclose(g_pi_s, s.T @ (a - a_hat) / a.numel())


def test_the_hellinger_distance_is_the_expectation_asaps_monte_carlo_estimates():
    """``1 - E_p sqrt(q / p)`` over many draws (what ASAP's L2C2 estimates with 4) against the closed form."""
    mu_a, mu_b, std = torch.tensor([[0.3, -0.2]]), torch.tensor([[0.0, 0.4]]), torch.tensor([0.5, 0.8])
    p, q = torch.distributions.Normal(mu_a, std), torch.distributions.Normal(mu_b, std)
    x = p.sample((200_000,))
    ratio = torch.exp(0.5 * (q.log_prob(x) - p.log_prob(x)).sum(-1))
    mc, se = 1 - ratio.mean().item(), ratio.std().item() / np.sqrt(len(ratio))
    assert abs(gaussian_hellinger_sq(mu_a, mu_b, std).item() - mc) < 4 * se
    assert gaussian_hellinger_sq(mu_a, mu_a, std).item() == 0.0


def test_l2c2_weights_follow_the_interpolation_it_drew():
    """eps, the draw's width, d = ||u||_inf + eps and both parts, by hand from the same draws."""
    assert l2c2_eps(1.0, 0.01, 1.0) == pytest.approx(0.01 / 0.99)
    with pytest.raises(ValueError, match="lambda_U 0.01"):
        l2c2_eps(0.01, 0.1, 1.0)
    w, v = torch.tensor([[1.0], [-1.0], [0.5]]), torch.tensor([[2.0], [0.0], [1.0]])
    s, s_next = torch.randn(6, 3, generator=torch.Generator().manual_seed(1)), torch.zeros(6, 3)
    std = torch.tensor([0.7])
    lu, ld, sigma, beta = 1.0, 0.01, 1.0, 0.1
    term, parts = l2c2_term(
        _linear(w), _linear(v), std, s, s_next, lu, ld, sigma, beta, torch.Generator().manual_seed(3)
    )
    eps = l2c2_eps(lu, ld, sigma)
    u = (torch.rand(s.shape, generator=torch.Generator().manual_seed(3)) * 2 - 1) * (
        sigma + (sigma - 1) * eps
    )
    s_bar = s + (s_next - s) * u
    d = u.abs().amax(-1) + eps
    lam = eps * lu / d
    pol = (lam * (1 - torch.exp(-(((s @ w - s_bar @ w) / std) ** 2).sum(-1) / 8))).mean()
    val = (beta * lam / d * ((s @ v - s_bar @ v).abs().squeeze(-1)) / 2).mean()
    assert parts["policy"] == pytest.approx(pol.item()) and parts["value"] == pytest.approx(val.item())
    assert term.item() == pytest.approx(pol.item() + val.item())


def test_the_gradient_share_splits_term_and_loss_and_leaves_the_update_alone():
    """A term and a loss with known gradients on one layer: the norms, the ratio and the cosine
    come out, and the accumulated gradient is bit for bit the one without the measurement."""

    def grads(measure: bool):
        torch.manual_seed(0)
        layer = torch.nn.Linear(3, 2)
        share = GradientShare(layer.parameters()) if measure else None
        x = torch.randn(8, 3)
        out = []
        for _ in range(2):  # two minibatches
            layer.zero_grad(set_to_none=True)
            term = 0.1 * (layer(x) ** 2).mean()
            term.backward()
            g_term = [p.grad.clone() for p in layer.parameters()]
            if share:
                share.term_done()
            loss = (layer(x) - 1.0).abs().mean()
            loss.backward()
            out.append([p.grad.clone() for p in layer.parameters()])
            g_rl = [b - a for a, b in zip(g_term, out[-1], strict=True)]
            if share:
                share.close()
                t, r, c = share.rows[-1]
                flat_t, flat_r = torch.cat([g.ravel() for g in g_term]), torch.cat([g.ravel() for g in g_rl])
                assert t == pytest.approx(flat_t.norm().item()) and r == pytest.approx(flat_r.norm().item())
                assert c == pytest.approx((flat_t @ flat_r / flat_t.norm() / flat_r.norm()).item())
        summary = share.summary() if share else {}
        return out, summary

    with_share, summary = grads(True)
    without, _ = grads(False)
    assert all(
        torch.equal(a, b)
        for ga, gb in zip(with_share, without, strict=True)
        for a, b in zip(ga, gb, strict=True)
    )
    assert summary["minibatches"] == 2 and 0 < summary["grad_ratio_median"]


@pytest.mark.parametrize("method", ["ppo_asap", "ppo_l2c2"])
def test_a_short_field_training_logs_the_gradient_share_and_serves_a_plain_policy(tmp_path, method):
    from policy_node.policy_files import load_net
    from policy_training.train import main as train

    out = tmp_path / method
    argv = ["--env", "Pendulum-v1", "--method", method, "--timesteps", "2048", "--out", str(out), "--quiet"]
    assert train(argv) == 0
    config = json.loads((out / "config.json").read_text())
    terms = config["smoothing_terms"]
    assert terms["updates"] == 1 and terms["last_update"]["minibatches"] == 320  # 10 epochs x 32
    assert 0 < terms["median_over_training"]["grad_ratio_median"] < np.inf
    rows = (out / "smoothing_terms.csv").read_text().splitlines()
    assert len(rows) == 2 and "grad_ratio_median" in rows[0]
    assert (out / "predictor_head.pt").exists() == (method == "ppo_asap")
    net = load_net(out / "policy.zip", "sb3")  # a plain SB3 policy: no head in the served file
    x = np.random.default_rng(0).normal(size=(4, 3))
    actor = torch.jit.load(str(out / "policy.pt"))
    assert np.allclose(net(x), actor(torch.as_tensor(x, dtype=torch.float32)).detach().numpy())
