"""Suppressor core, no rclpy: source-noise injection and the first-order beta-smoother.

Paper Sec. III-C: ``u_raw_t = u_pi_t + eta_t`` and
``u_app_t = (1 - beta) u_app_{t-1} + beta u_raw_t`` with ``u_app_0 = u_raw_0``, ``beta in (0, 1]``;
``beta = 1`` is the unsuppressed path. Two places the smoother acts (DESIGN.md):

- ``command``: the deployable layer, smooths the whole command ``u_pi + eta`` as above;
- ``injection``: the paper's CI-3 intervention, smooths only the injected perturbation,
  ``u_app = u_pi + eta_f`` with ``eta_f`` the same recursion applied to ``eta``
  (``eta_f_0 = eta_0``), so the raw closed loop is untouched and noise 0 changes nothing.

Noise is drawn from the stream ``(seed, episode, STREAM_NOISE)`` one standard-normal vector per
step, so paired conditions (white vs filtered, command vs injection) share the realisation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planar_quad_common.seeding import STREAM_NOISE, episode_rng
from suppressor_node.chain import FilterChain, check_chain, parse_chain
from suppressor_node.filters import Smoother

MODES = ("command", "injection")
NOISE_KINDS = ("none", "white", "ou")


def stationary_variance_ratio(beta: float) -> float:
    """Var(F_beta w) / Var(w) for white w: ``beta / (2 - beta)``."""
    check_beta(beta)
    return beta / (2.0 - beta)


def beta_for_variance_ratio(ratio: float) -> float:
    """The smoother's beta whose white-noise variance ratio beta / (2 - beta) equals ``ratio`` (a
    labelled diagnostic: what a reported reduction would imply if it were the filter's alone).

    >>> round(beta_for_variance_ratio(0.15 / 1.85), 12)
    0.15
    """
    if not 0 < ratio <= 1:
        raise ValueError(f"variance ratio {ratio!r} must lie in (0, 1]")
    return 2 * ratio / (1 + ratio)


def check_beta(beta: float) -> float:
    """``beta`` as a float, or ValueError naming it: the smoother needs ``0 < beta <= 1``."""
    b = float(beta)
    if not (0.0 < b <= 1.0):
        raise ValueError(f"beta={beta!r} is outside (0, 1]: 1 is the unsuppressed path, smaller smooths more")
    return b


class BetaSmoother(Smoother):
    """``y_t = (1 - beta) y_{t-1} + beta x_t``, ``y_0 = x_0``, for vectors of any length: the
    chain's smoother stage on its own, beta checked by :func:`check_beta`."""

    def __init__(self, beta: float) -> None:
        super().__init__("smoother", check_beta(beta))


@dataclass(frozen=True)
class NoiseConfig:
    """Source noise: ``none``, ``white`` Gaussian of std ``std``, or ``ou``: the stationary
    AR(1) (discretised Ornstein-Uhlenbeck) ``eta_t = rho eta_{t-1} + sqrt(1 - rho^2) std w_t``,
    ``eta_0 = std w_0``, whose per-step correlation is ``rho = correlation`` and variance std^2."""

    kind: str = "none"
    std: float = 0.0
    correlation: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in NOISE_KINDS:
            raise ValueError(f"noise kind {self.kind!r} unknown; expected one of {', '.join(NOISE_KINDS)}")
        if not (np.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"noise std={self.std!r} must be a finite number >= 0")
        if not (0.0 <= self.correlation < 1.0):
            raise ValueError(f"noise correlation={self.correlation!r} must lie in [0, 1)")


class FleetNoise:
    """The source noise of a fleet's slots, slot i its own ``(seed_i, episode_i)`` stream
    (``SeedSequence([STREAM_NOISE, seed, episode])``; step k from its k-th ``dim`` standard
    normals, drawn for every kind: common random numbers), computed for every slot at once, each
    slot's normals drawn :attr:`BLOCK` steps at a time (numpy's generators stream by value, so a
    block gives the draws one at a time would: tested)."""

    BLOCK = 16

    def __init__(self, config: NoiseConfig, dim: int, slots: list[tuple[int, int]]) -> None:
        self.config, self.dim = config, int(dim)
        self._rngs = [episode_rng(seed, episode, STREAM_NOISE) for seed, episode in slots]
        self._next = 0
        self._prev = np.zeros((len(slots), self.dim))
        self._w = np.zeros((len(slots), 0, self.dim))
        self._w_first = 0  # the step of self._w[:, 0]

    @property
    def next_step(self) -> int:
        return self._next

    def _draws(self, k: int) -> np.ndarray:
        """Every slot's standard normals of step ``k`` (steps are drawn in order)."""
        while k >= self._w_first + self._w.shape[1]:
            self._w_first += self._w.shape[1]
            self._w = np.stack([r.standard_normal((self.BLOCK, self.dim)) for r in self._rngs])
        return self._w[:, k - self._w_first]

    def sample(self, step: int) -> np.ndarray:
        """eta ``(n, dim)`` of ``step``; skipped steps are drawn and discarded."""
        step = int(step)
        if step < self._next:
            raise ValueError(f"noise for step {step} was already drawn (next is {self._next})")
        c = self.config
        if c.kind == "none" or c.std == 0.0:
            self._next = step + 1  # no noise: nothing to draw, however far the step jumps
            return np.zeros((len(self._rngs), self.dim))
        while True:
            w = self._draws(self._next)
            if c.kind == "white" or self._next == 0:
                eta = c.std * w
            else:
                eta = c.correlation * self._prev + np.sqrt(1.0 - c.correlation**2) * c.std * w
            self._prev = eta
            self._next += 1
            if self._next > step:
                return eta


class NoiseSource:
    """Per-episode seeded source noise of dimension ``dim``; ``sample(step)`` gives eta_step: a
    :class:`FleetNoise` of the one slot ``(seed, episode)``."""

    def __init__(self, config: NoiseConfig, dim: int, seed: int) -> None:
        self.config, self.dim, self.seed = config, int(dim), int(seed)
        self.episode = -1
        self._slot: FleetNoise | None = None

    def reset(self, episode: int) -> None:
        self.episode = int(episode)
        self._slot = FleetNoise(self.config, self.dim, [(self.seed, self.episode)])

    def sample(self, step: int | None = None) -> np.ndarray:
        """eta for ``step`` (default: the next one); skipped steps are drawn and discarded so
        eta_k always comes from the k-th draw of the episode's stream."""
        if self._slot is None:
            raise RuntimeError("NoiseSource.sample before reset(episode)")
        return self._slot.sample(self._slot.next_step if step is None else step)[0]


@dataclass(frozen=True)
class SuppressorConfig:
    """Everything that defines the suppressor's output for a given input sequence."""

    beta: float = 1.0
    mode: str = "command"
    noise: NoiseConfig = NoiseConfig()
    seed: int = 0
    dim: int = 2
    enabled: bool = True
    #: The filter chain as YAML/JSON text (:mod:`suppressor_node.filters`); empty: the paper's
    #: smoother at ``beta``, bit for bit.
    chain: str = ""
    #: The step period the chain's time-based values (tau, Hz, per-second limits) refer to.
    step_period: float = 0.02

    def __post_init__(self) -> None:
        check_beta(self.beta)
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r} unknown; expected one of {', '.join(MODES)}")
        if self.dim < 1:
            raise ValueError(f"action dimension {self.dim!r} must be >= 1")
        if self.chain.strip():  # refuses a bad chain now, naming the stage and the value
            check_chain(self.chain, self.dim, self.step_period)

    def make_chain(self) -> FilterChain:
        """A fresh chain of this configuration (the default: one smoother at ``beta``)."""
        if not self.chain.strip():
            return FilterChain([Smoother("stage 0 (smoother)", self.beta)], self.dim)
        return parse_chain(self.chain, self.dim, self.step_period)


@dataclass(frozen=True)
class StepResult:
    """One suppressor step: the policy command, the injected noise, u_raw and u_app."""

    u_pi: np.ndarray
    eta: np.ndarray
    u_raw: np.ndarray
    u_app: np.ndarray


class _Path:
    """What the one-vehicle and the fleet suppressor share: staged reconfiguration and the
    paper's mixing of the policy command, the noise and the smoother.

    One rule for every runtime change of the chain or of ``enabled``: the new chain starts from
    the last output actually sent (and the change that reached it), so no stage's limit is
    exceeded across the change. "Output" is the chain's own: the command in command mode, the
    filtered noise in injection mode (0 while disabled). ``enabled`` false is the one bypass:
    ``u_pi`` goes out untouched from the next step."""

    config: SuppressorConfig
    _pending: SuppressorConfig
    smoother: FilterChain
    #: The chain-domain values sent last and before it (None: none yet, or at rest on
    #: ``last_out`` after another source's command): the change that reached ``last_out``.
    last_out: np.ndarray | None = None
    before_out: np.ndarray | None = None

    def reconfigure(self, **changes: Any) -> None:
        """Validate and stage changes (see the class docstring for when each applies)."""
        self._pending = replace(self._pending, **changes)
        resumed = self._pending.enabled and not self.config.enabled
        self.config = replace(self.config, beta=self._pending.beta, enabled=self._pending.enabled)
        if not self.config.chain.strip():  # beta drives the default chain's smoother
            stage = self.smoother.stages[0]
            assert isinstance(stage, Smoother)
            stage.beta = self.config.beta
        if resumed:  # the chain's state is stale: it goes on from what went out while disabled
            self._continue(self.smoother)

    def apply_chain_now(self) -> None:
        """Take a staged filter chain at once instead of at the next reset (message types without
        episodes): the new chain starts from the last output sent."""
        self.config = replace(self.config, chain=self._pending.chain)
        self.smoother = self._continue(self.config.make_chain())

    def _continue(self, chain: FilterChain) -> FilterChain:
        last, before = self.last_out, self.before_out
        if last is not None:
            at_rest = before is None or before.shape != last.shape
            chain.hold(last, np.zeros_like(last) if at_rest else last - before)
        return chain

    def _sent(self, out: np.ndarray, at_rest: bool = False) -> None:
        """Record the chain-domain value that went out (``at_rest``: reached by no change)."""
        self.before_out = None if at_rest else self.last_out
        self.last_out = out

    def sent_instead(self, u_sent: np.ndarray) -> None:
        """Another command than the filter's output went out (the watchdog's safe command, a held
        one): in command mode the filter continues from what was sent, at rest, so resumed input
        starts from it instead of jumping back to the pre-timeout output. In injection mode the
        filter shapes the noise alone, which the safe command did not touch: its state is kept."""
        if self.config.mode == "command":
            u = np.array(u_sent, dtype=float)
            self._sent(u, at_rest=True)
            if self.config.enabled:
                self.smoother.hold(u)

    def _forget_output(self) -> None:
        """A new episode or batch: its chain starts from its first input."""
        self.last_out = self.before_out = None

    def _mix(self, u_pi: np.ndarray, eta: np.ndarray) -> StepResult:
        """``u_raw = u_pi + eta``, and ``u_app`` by mode: the smoothed command, or ``u_pi``
        plus the smoothed noise (``enabled`` false: ``u_pi`` untouched)."""
        u_raw = u_pi + eta
        if not self.config.enabled:
            u_app = u_pi.copy()
            self._sent(u_app if self.config.mode == "command" else np.zeros_like(eta))
        elif self.config.mode == "command":
            u_app = self.smoother(u_raw)
            self._sent(u_app)
        else:
            shaped = self.smoother(eta)
            u_app = u_pi + shaped
            self._sent(shaped)
        return StepResult(u_pi=u_pi, eta=eta, u_raw=u_raw, u_app=u_app)


class Suppressor(_Path):
    """Noise injection plus beta-smoother (see module docstring); reset at every episode start.

    ``beta`` and ``enabled`` changes apply from the next step; a new mode, noise or seed from
    the next :meth:`reset`, so one rollout never mixes two configurations.
    """

    def __init__(self, config: SuppressorConfig) -> None:
        self.config = config
        self._pending = config
        self.smoother = config.make_chain()
        self.noise = NoiseSource(config.noise, config.dim, config.seed)
        self.episode = -1
        self.next_step = 0

    def reset(self, episode: int) -> None:
        """Start ``episode``: fresh filter state and the episode's noise stream."""
        self.config = self._pending
        self.smoother = self.config.make_chain()
        self.noise = NoiseSource(self.config.noise, self.config.dim, self.config.seed)
        self.noise.reset(episode)
        self.episode = int(episode)
        self.next_step = 0
        self._forget_output()

    def step(self, u_pi: np.ndarray, step: int | None = None) -> StepResult:
        """Apply the suppressor to the policy command of ``step`` (default: the next step)."""
        u_pi = np.asarray(u_pi, dtype=float)
        if u_pi.shape != (self.config.dim,):
            raise ValueError(f"command has shape {u_pi.shape}, expected ({self.config.dim},)")
        step = self.next_step if step is None else int(step)
        eta = self.noise.sample(step)
        self.next_step = step + 1
        return self._mix(u_pi, eta)

    def __call__(self, u_pi: np.ndarray, episode: int, step: int) -> np.ndarray:
        """The reference runner's input-path interface: u_app for (episode, step)."""
        if episode != self.episode:
            self.reset(episode)
        return self.step(u_pi, step).u_app


class FleetSuppressor(_Path):
    """The suppressor for a fleet: slot i is rollout ``(seed_i, episode_i)`` with its own
    filter state and its own noise stream ``(seed_i, episode_i)``, so slot i's output is
    exactly what :class:`Suppressor` gives for that rollout alone. The config's ``seed`` is
    not used: each slot's seed is the run seed it carries. Configuration changes apply from
    the next :meth:`reset` (``beta``/``enabled`` from the next step, as for one vehicle)."""

    def __init__(self, config: SuppressorConfig) -> None:
        self.config = config
        self._pending = config
        self.slots: list[tuple[int, int]] = []
        self.noise = FleetNoise(config.noise, config.dim, [])
        self.smoother = config.make_chain()
        self.next_step = 0

    def reset(self, slots: list[tuple[int, int]]) -> None:
        """Start a batch: fresh filter states and each slot's noise stream."""
        self.config = self._pending
        self.slots = [(int(s), int(e)) for s, e in slots]
        self.noise = FleetNoise(self.config.noise, self.config.dim, self.slots)
        self.smoother = self.config.make_chain()
        self.next_step = 0
        self._forget_output()

    def step(self, u_pi: np.ndarray, step: int | None = None) -> StepResult:
        """Apply the suppressor to the fleet's policy commands ``(n, dim)`` of ``step``."""
        u_pi = np.asarray(u_pi, dtype=float)
        n, dim = len(self.slots), self.config.dim
        if u_pi.shape != (n, dim):
            raise ValueError(f"fleet command has shape {u_pi.shape}, expected ({n}, {dim})")
        step = self.next_step if step is None else int(step)
        eta = self.noise.sample(step) if n else np.zeros((0, dim))
        self.next_step = step + 1
        return self._mix(u_pi, eta)

    def __call__(self, u_pi: np.ndarray, step: int) -> np.ndarray:
        """The fleet reference runner's input-path interface."""
        return self.step(u_pi, step).u_app


def beta_chain_clash(beta: Any, chain: Any) -> str | None:
    """Why ``beta`` and ``filter_chain`` cannot be set together, or None: beta drives the
    default chain only, so with a chain it would be ignored (at start-up as at runtime)."""
    if beta is None or chain is None or not str(chain).strip() or beta == 1.0:
        return None
    return (
        f"parameters beta={beta} and filter_chain refused together: beta drives the default chain only "
        "and a filter_chain replaces it (leave beta at 1.0 and give the chain a smoother stage)"
    )


def config_from_params(params: dict, dim: int = 2) -> SuppressorConfig:
    """The :class:`SuppressorConfig` a suppressor node runs with these node parameters
    (missing ones take the node's defaults): the one mapping, used by the node and by
    whoever rebuilds its output offline (reference runner, harness)."""
    noise = NoiseConfig(
        kind=params.get("noise_kind", "none"),
        std=float(params.get("noise_std", 0.0)),
        correlation=float(params.get("noise_correlation", 0.0)),
    )
    return SuppressorConfig(
        beta=float(params.get("beta", 1.0)),
        mode=params.get("mode", "command"),
        noise=noise,
        seed=int(params.get("seed", 0)),
        dim=dim,
        enabled=bool(params.get("enabled", True)),
        chain=str(params.get("filter_chain", "")),
        step_period=float(params.get("step_period", 0.02)),
    )
