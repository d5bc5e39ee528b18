"""Reference deep-RL agents ``sac`` and ``td3``: skrl's JAX SAC and TD3, one decision at a time (issue 11).

The algorithms are the library's (``skrl.agents.jax.sac.SAC``, ``skrl.agents.jax.td3.TD3``,
skrl 2.1 with jax, flax and optax — no torch): their losses, twin critics, target networks,
Adam steps, entropy tuning (SAC), delayed actor and target smoothing (TD3) run unchanged.
This module drives them from the suite's :class:`~grl_bench.agent.Agent` protocol as skrl's
``SequentialTrainer`` does with one environment:

* ``act(s)`` → ``skrl_agent.act(s, timestep=t)`` (a policy sample; TD3 adds its exploration
  noise); ``act(s, greedy=True)`` → the policy's mean action, what skrl's own trainers
  evaluate with (``stochastic_evaluation=False``).
* ``update(s, a, r, s′, a′, terminated, episode_end)`` → ``record_transition`` then
  ``post_interaction(timestep=t)``: (s, a, r, s′, terminated) goes into the replay memory
  and skrl takes its gradient step(s) once ``t >= learning_starts``.
* The one difference from skrl's loop is the suite's SARSA order: a′ is sampled before the
  update of decision t (skrl samples it after), i.e. with a policy one gradient step older.

One configuration for every task, each from a named published baseline (docs/baselines.md
has the table, the sources and the measurements against the published scores):

* ``sac``: SimBa's SAC baseline (Lee et al. 2025, SonyResearch/simba ``configs/agent/sac.yaml``,
  ``configs/base.yaml``): 256-256 ReLU MLPs, orthogonal initialisation, Adam 3·10⁻⁴, batch 256,
  replay 10⁶, α₀ = 1 with target entropy −d_a, τ = 0.005, γ = 0.99, a state-dependent log σ
  in [−10, 2], 5000 random decisions before the first update, then 2 gradient steps per
  decision (SimBa's ``updates_per_interaction_step``; one per env step at its action repeat 2).
* ``td3``: Fujimoto et al. 2018 (Table 3): 400-300 ReLU MLPs, Adam 10⁻³, batch 100, replay 10⁶,
  exploration N(0, 0.1), target smoothing N(0, 0.2) clipped at 0.5, policy delay 2, and the
  same schedule as ``sac`` (the paper's 10,000 random env steps are 5000 decisions at repeat
  2; one gradient step per env step).
* The warm-up and the first gradient step are capped at 10 % of the run's decisions
  (``warmup_fraction``; SimBa's 5000 are 10 % of its 50,000 decisions at 100k env steps), so a
  run with few decisions (navigation's 5000) is not all warm-up; the first gradient step waits
  for one full batch.

Rules chosen here (each measured or checked in the skrl 2.1.1 source):

* **SAC's policy is tanh-squashed** (:class:`SquashedGaussianMixin`, Haarnoja et al. 2018,
  App. C): a = c + h·tanh(u), u ~ N(μ(s), σ(s)²). skrl's example policy (``GaussianMixin``)
  samples an unsquashed Gaussian around a tanh mean and leaves the box to the environment's
  clipping; that policy's mean ran into a corner of the box and it did not learn, where the
  squashed one did (measured: docs/agent_notes.md#deep_rl).
* **Fresh noise in SAC's policy loss** (:class:`KeyStream`). skrl's mixins keep their PRNG
  key and counter in Python attributes, which ``jax.jit`` reads once, at trace time: in
  skrl's compiled ``_update_policy`` the reparameterisation noise is the same at every
  gradient step (measured: docs/agent_notes.md#deep_rl). Here every policy call gets its key
  through skrl's state-preprocessor slot (the tasks have no separate state), drawn from the
  agent's generator.
* **Seeding.** Everything random derives from the agent's ``seed``: each network gets its
  own initialisation key (skrl's default, one global key, initialises the twin critics —
  and their targets — identically, so they stay equal), the sampling keys come from the
  agent's generator, and the replay memory samples with it (skrl's ``RandomMemory`` uses
  NumPy's global one).
* **Replay memory in NumPy** (:class:`SeededMemory`): the same circular buffer and uniform
  sampling without replacement as skrl's ``RandomMemory``, which keeps JAX arrays: every
  write copies the buffer and every batch is a chain of eager gathers (timed:
  docs/agent_notes.md#deep_rl).
  Target networks are soft-updated by one compiled call (:class:`JitPolyak`), same formula.
* **Observations** are fed as the env gives them (SimBa's SAC: ``normalize_observation: false``); the
  reward is the runner's decision reward (the mean control-step reward of the decision).
* **Threads**: importing this module (or grl_bench.agents.deep_rl_models, which it imports
  first) before jax sets ``JAX_PLATFORMS=cpu`` and a one-thread XLA CPU client
  (``PJRT_NPROC=1``, plus ``--xla_cpu_multi_thread_eigen=false``), unless already set, so
  parallel workers do not compete. ``XLA_FLAGS`` alone does not do it with jaxlib 0.10
  (measured: docs/agent_notes.md#deep_rl).
* **Split**: the networks (:class:`SquashedGaussianMixin`, :class:`KeyStream`,
  :class:`JitPolyak`, the model classes) and :class:`SeededMemory` are in
  grl_bench.agents.deep_rl_models; this module holds the configs and the agents.
* **Save → load → continue** restores every network, target network and optimizer state,
  the entropy coefficient, the replay memory, the noise keys and the counters — NumPy arrays
  only in the state — so a restored agent continues exactly (``tests/test_baselines.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import gymnasium
import numpy as np
from grl_bench.agents.deep_rl_models import (  # first: it sets the XLA CPU client up before jax is imported
    CPU,
    JitPolyak,
    KeyStream,
    SeededMemory,
    SquashedGaussianMixin,
    _from_numpy,
    _model_classes,
    _to_numpy,
)

from grl_bench.agent import Agent
from grl_bench.config import AgentConfig, param, part
from grl_bench.field.kernel import Array

try:
    import jax
    import jax.numpy as jnp
    from skrl.agents.jax.sac import SAC, SAC_CFG
    from skrl.agents.jax.td3 import TD3, TD3_CFG
    from skrl.resources.noises.jax import GaussianNoise
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(f"the sac/td3 baselines need skrl with JAX: pip install 'grl-bench[baselines]' ({exc})") from exc

__all__ = ["CPU", "DeepRLConfig", "JitPolyak", "KeyStream", "NetworkConfig", "SACAgent", "SACConfig", "SeededMemory",
           "SkrlAgent", "SquashedGaussianMixin", "TD3Agent", "TD3Config"]
"""The networks and the replay memory live in grl_bench.agents.deep_rl_models; their names stay importable here."""


def _hidden(text: str) -> tuple[int, ...]:
    return tuple(int(h) for h in text.split(",") if h.strip())


def _valid_hidden(text: str) -> bool:
    try:
        sizes = _hidden(text)
    except ValueError:
        return False
    return len(sizes) >= 1 and all(h >= 1 for h in sizes)


# ---------------------------------------------------------------------- configs
@dataclass(frozen=True)
class NetworkConfig(AgentConfig):
    """The networks of a deep-RL agent and their optimiser: widths, batch and Adam step (a part of
    :class:`SACConfig` and :class:`TD3Config`, each with its source's values)."""

    batch_size: int = param(256, ge=1)
    """Transitions per gradient step."""
    learning_rate: float = param(3e-4, gt=0.0)
    """Adam step of every network (and of SAC's temperature)."""
    hidden_sizes: str = "256,256"
    """Hidden ReLU layers of every network, comma-separated widths."""

    def _check(self) -> None:
        self._require(_valid_hidden(self.hidden_sizes), "hidden_sizes",
                      "comma-separated positive layer widths, e.g. 256,256")


@dataclass(frozen=True)
class DeepRLConfig(AgentConfig):
    """What SAC and TD3 share: the schedule of SimBa's SAC baseline (Lee et al. 2025,
    ``configs/base.yaml`` and ``buffer/numpy_uniform.yaml`` of SonyResearch/simba), which is
    also TD3's (Fujimoto et al. 2018: one gradient step per env step, a random warm-up).
    The networks, batch and learning rate are each agent's (:class:`SACConfig`, :class:`TD3Config`)."""

    networks: NetworkConfig = part(NetworkConfig)
    """Widths, batch and Adam step (each agent sets its source's)."""

    gamma: float = param(0.99, ge=0.0, lt=1.0)
    """Discount factor (SimBa's rule gives 0.99 on dm_control at action repeat 2; SAC and TD3 papers: 0.99)."""
    polyak: float = param(0.005, gt=0.0, le=1.0)
    """Target-network averaging rate τ (SimBa, SAC and TD3 papers: 0.005)."""
    gradient_steps: int = param(2, ge=1)
    """Gradient steps per decision: SimBa's ``updates_per_interaction_step`` = 2, i.e. one per env
    step at its action repeat of 2, as in the SAC and TD3 papers (one per env step at repeat 1)."""
    random_timesteps: int = param(5000, ge=0)
    """Decisions of uniform random actions first (SimBa: 5000, its buffer's ``min_length``; TD3
    paper: 10,000 env steps, the same at repeat 2), at most ``warmup_fraction`` of the run."""
    learning_starts: int = 5000
    """Decisions before the first gradient step (SimBa: when the 5000 random transitions are in),
    at most ``warmup_fraction`` of the run but at least one batch (a smaller batch would recompile
    skrl's update for every size)."""
    warmup_fraction: float = param(0.1, ge=0.0, le=1.0)
    """Cap of the warm-up as a fraction of the run's decisions (SimBa: 5000 of 50,000 decisions at
    100k env steps), so a run with fewer decisions (navigation: 5000) still learns."""
    grad_norm_clip: float = param(0.0, ge=0.0)
    """Global gradient-norm clip, 0 = off (SimBa, SAC and TD3 papers: none)."""
    memory_size: int = param(1_000_000, ge=1)
    """Replay capacity in decisions (SimBa, SAC and TD3 papers: 10⁶)."""
    reward_sum: bool = False
    """Learn from a decision's summed control-step reward (r̄ × action repeat), as SimBa's
    ``RepeatAction`` wrapper gives it, instead of the runner's mean r̄ (docs/baselines.md)."""

    def _check(self) -> None:
        self._require(self.learning_starts >= self.networks.batch_size, "learning_starts",
                      "learning_starts >= batch_size (every batch full: one compiled shape)")


@dataclass(frozen=True)
class SACConfig(DeepRLConfig):
    """SimBa's SAC baseline (``configs/agent/sac.yaml``): 256-256 ReLU MLPs with orthogonal
    initialisation, Adam 3·10⁻⁴ for actor, critics and temperature, batch 256, α₀ = 1,
    target entropy −d_a, a state-dependent log σ bounded in [−10, 2] by a tanh."""

    networks: NetworkConfig = part(NetworkConfig, batch_size=256, learning_rate=3e-4, hidden_sizes="256,256")
    """Batch 256 (SimBa ``sample_batch_size``; SAC paper: 256); Adam 3·10⁻⁴ for the actor, the critics
    and the temperature (SimBa; SAC paper); 256-256 hidden ReLU layers (SimBa's MLP block; SAC paper)."""
    learn_entropy: bool = True
    """Tune the entropy coefficient α (SimBa, SAC paper v2)."""
    initial_entropy_value: float = param(1.0, gt=0.0)
    """Initial α (SimBa ``temp_initial_value``)."""
    target_entropy: float = 0.0
    """Target entropy; 0 means −d_a (SimBa ``temp_target_entropy_coef`` −1 × d_a; skrl's default)."""
    min_log_std: float = -10.0
    """Lower bound of the policy's log σ (SimBa's NormalTanhPolicy)."""
    max_log_std: float = 2.0
    """Upper bound of the policy's log σ (SimBa's NormalTanhPolicy)."""

    def _check(self) -> None:
        super()._check()
        self._require(self.max_log_std > self.min_log_std, "max_log_std", "max_log_std > min_log_std")


@dataclass(frozen=True)
class TD3Config(DeepRLConfig):
    """Fujimoto et al. 2018 (TD3), Table 3 and §6.1: 400-300 ReLU networks, Adam 10⁻³, batch 100,
    exploration noise N(0, 0.1), target smoothing N(0, 0.2) clipped at 0.5, policy delay 2."""

    networks: NetworkConfig = part(NetworkConfig, batch_size=100, learning_rate=1e-3, hidden_sizes="400,300")
    """Batch 100, Adam 10⁻³ for the actor and the critics, 400-300 hidden ReLU layers (TD3 paper)."""
    policy_delay: int = param(2, ge=1)
    """Critic steps per actor and target step (TD3 paper: d = 2)."""
    exploration_std: float = param(0.1, ge=0.0)
    """σ of the Gaussian exploration noise (TD3 paper: N(0, 0.1)); 0 = none."""
    smooth_std: float = param(0.2, ge=0.0)
    """σ of the target-policy smoothing noise (TD3 paper: N(0, 0.2)); 0 = none."""
    smooth_clip: float = param(0.5, gt=0.0)
    """Clip of the smoothing noise (TD3 paper: 0.5)."""


# ---------------------------------------------------------------------- the agents
DC = TypeVar("DC", bound=DeepRLConfig)
"""The config type of a skrl agent."""


class SkrlAgent(Agent[DC]):
    """A skrl JAX off-policy agent behind the suite's Agent protocol (module docstring)."""

    Config: ClassVar[type[AgentConfig]] = DeepRLConfig
    ROLES: ClassVar[tuple[str, ...]] = ()
    OPTIMIZERS: ClassVar[tuple[str, ...]] = ()
    ORTHOGONAL: ClassVar[bool] = False
    """Orthogonal initialisation (SimBa's SAC) instead of Flax's default (TD3's PyTorch-era layers)."""

    def __init__(self, env: gymnasium.Env, config: DC | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg = self.config
        self.obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32)
        low, high = float(self.info.action_low), float(self.info.action_high)
        self.act_space = gymnasium.spaces.Box(low, high, (self.action_dim,), np.float32)
        log_std = (getattr(cfg, "min_log_std", -10.0), getattr(cfg, "max_log_std", 2.0))
        self.classes = _model_classes(_hidden(cfg.networks.hidden_sizes), low, high, *log_std,
                                      orthogonal=self.ORTHOGONAL)
        seeds = self.rng.integers(0, 2**31 - 1, size=len(self.ROLES) + 4)
        self._keys = [jax.random.PRNGKey(int(s)) for s in seeds]
        self.models: dict[str, Any] = {}
        dummy = {"observations": jnp.zeros((1, self.obs_dim)), "taken_actions": jnp.zeros((1, self.action_dim))}
        for i, role in enumerate(self.ROLES):
            model = self._make_model(role)
            model.init_state_dict(dummy, role=role, key=self._keys[i])
            self.models[role] = model
        self.memory = SeededMemory(self.rng, memory_size=cfg.memory_size, num_envs=1, device=CPU, replacement=False)
        self.skrl = self._make_skrl_agent(cfg)
        self.skrl.init()
        self.skrl.enable_training_mode(True)
        self.decisions = 0
        self.action_repeat = 1
        """Control steps per decision (:meth:`set_action_repeat`); scales the reward if ``reward_sum``."""
        self.warmup = cfg.random_timesteps
        """Decisions of uniform random actions (``random_timesteps``, capped by :meth:`set_budget`)."""

    # subclasses
    def _make_model(self, role: str) -> Any:
        raise NotImplementedError

    def _make_skrl_agent(self, cfg: Any) -> Any:
        raise NotImplementedError

    def _common_cfg(self, cfg: Any) -> dict[str, Any]:
        # random_timesteps=0: the warm-up is drawn here (act), from the agent's generator
        return {"gradient_steps": cfg.gradient_steps, "batch_size": cfg.networks.batch_size,
                "discount_factor": cfg.gamma, "polyak": cfg.polyak, "learning_rate": cfg.networks.learning_rate,
                "random_timesteps": 0, "learning_starts": cfg.learning_starts, "grad_norm_clip": cfg.grad_norm_clip}

    def _experiment(self, cfg_obj: Any) -> Any:
        cfg_obj.experiment.write_interval = 0  # no TensorBoard files
        cfg_obj.experiment.checkpoint_interval = 0  # the suite saves through state_dict
        return cfg_obj

    # protocol
    def set_budget(self, decisions: int) -> None:
        """Cap the warm-up and the first gradient step at ``warmup_fraction`` of the run's decisions."""
        cfg = self.config
        cap = int(cfg.warmup_fraction * decisions)
        self.warmup = min(cfg.random_timesteps, cap)
        self.skrl.cfg.learning_starts = max(cfg.networks.batch_size, min(cfg.learning_starts, cap))

    def set_action_repeat(self, repeat: int) -> None:
        """Keep the run's action repeat (the factor of ``reward_sum``)."""
        if int(repeat) < 1:
            raise ValueError(f"action repeat must be a positive integer, got {repeat!r}")
        self.action_repeat = int(repeat)

    @property
    def learning_starts(self) -> int:
        """The decision of the first gradient step (skrl's ``learning_starts``)."""
        return int(self.skrl.cfg.learning_starts)

    @property
    def gradient_steps_taken(self) -> int:
        """Gradient steps so far: batches skrl's update loop drew from the replay memory."""
        return self.memory.batches_drawn

    def _obs(self, obs: Array, as_jax: bool = True) -> Any:
        o = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        if not np.all(np.isfinite(o)):
            raise ValueError(f"observation must be finite, got {obs}")
        return jnp.asarray(o) if as_jax else o

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """A sample of the behaviour policy (clipped to the box); greedy: the policy's mean action."""
        lo, hi = self.info.action_low, self.info.action_high
        if greedy:
            return np.clip(np.asarray(self._mean_action(self._obs(obs)), dtype=np.float64)[0], lo, hi)
        if self.decisions < self.warmup:  # skrl's random_act, from the agent's generator
            return self.rng.uniform(lo, hi, self.action_dim)
        actions, _ = self.skrl.act(self._obs(obs), None, timestep=self.decisions, timesteps=self.decisions + 1)
        return np.clip(np.asarray(actions, dtype=np.float64)[0], lo, hi)  # in the box already (tanh / TD3's clip)

    def _mean_action(self, obs: Any) -> Any:
        """The deterministic policy output (what skrl's trainers evaluate with)."""
        policy = self.skrl.policy
        return policy.apply(policy.state_dict.params, {"observations": obs}, "policy")[0]

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """skrl's record_transition + post_interaction for decision t (one gradient step once t ≥ learning_starts)."""
        a = np.asarray(action, dtype=np.float32).reshape(1, -1)
        t = self.decisions
        scale = self.action_repeat if self.config.reward_sum else 1
        self.skrl.record_transition(  # NumPy in: the memory is NumPy (SeededMemory)
            observations=self._obs(obs, False), states=None, actions=a,
            rewards=np.full((1, 1), reward * scale, dtype=np.float32), next_observations=self._obs(next_obs, False),
            next_states=None, terminated=np.full((1, 1), bool(terminated), dtype=np.int8),
            truncated=np.full((1, 1), bool(episode_end and not terminated), dtype=np.int8), infos={},
            timestep=t, timesteps=t + 1)
        self.skrl.post_interaction(timestep=t, timesteps=t + 1)
        # JAX dispatches asynchronously: wait here, so the runner's timings charge the update, not the next act
        jax.block_until_ready([m.state_dict.params for m in self.models.values()])
        self.decisions += 1
        return {}

    # persistence
    def _extra_state(self) -> dict[str, Any]:
        return {}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        """Generator, networks, optimizers, replay memory, sampling keys and counters (NumPy only)."""
        return {**super().state_dict(), "decisions": self.decisions, "warmup": self.warmup,
                "action_repeat": self.action_repeat,
                "learning_starts": self.learning_starts,
                "params": {r: _to_numpy(m.state_dict.params) for r, m in self.models.items()},
                "optimizers": {n: _to_numpy(getattr(self.skrl, n)) for n in self.OPTIMIZERS},
                "memory": self.memory.state_dict(), **self._extra_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        super().load_state_dict(state)
        self.decisions = int(state["decisions"])
        self.warmup = int(state["warmup"])
        self.action_repeat = int(state["action_repeat"])
        self.skrl.cfg.learning_starts = int(state["learning_starts"])
        for role, leaves in state["params"].items():
            m = self.models[role]
            m.state_dict = m.state_dict.replace(params=_from_numpy(m.state_dict.params, leaves))
        for name, leaves in state["optimizers"].items():
            setattr(self.skrl, name, _from_numpy(getattr(self.skrl, name), leaves))
        self.memory.load_state_dict(state["memory"])
        self._load_extra_state(state)


class SACAgent(SkrlAgent[SACConfig]):
    """skrl's JAX SAC (Haarnoja et al. 2018, twin critics, learned α)."""

    name = "sac"
    Config = SACConfig
    description = "reference: skrl's JAX SAC at SimBa's SAC-baseline configuration (docs/baselines.md)"
    ROLES = ("policy", "critic_1", "critic_2", "target_critic_1", "target_critic_2")
    ORTHOGONAL = True

    @property
    def OPTIMIZERS(self) -> tuple[str, ...]:  # type: ignore[override]
        cfg = self.config
        opts = ("policy_optimizer", "critic_1_optimizer", "critic_2_optimizer")
        return (*opts, "entropy_optimizer") if cfg.learn_entropy else opts

    def _make_model(self, role: str) -> Any:
        actor, _, critic = self.classes
        if role == "policy":
            return actor(self.obs_space, None, self.act_space, CPU)
        return critic(self.obs_space, None, self.act_space, CPU)

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """As :meth:`SkrlAgent.update`; the stats carry the entropy coefficient α after the step."""
        super().update(obs, action, reward, next_obs, next_action, terminated, episode_end)
        return {"alpha": float(np.asarray(self.skrl._entropy_coefficient).reshape(-1)[0])}

    def _make_skrl_agent(self, cfg: SACConfig) -> Any:
        sac_cfg = self._experiment(SAC_CFG(
            **self._common_cfg(cfg), learn_entropy=cfg.learn_entropy, initial_entropy_value=cfg.initial_entropy_value,
            target_entropy=cfg.target_entropy if cfg.target_entropy != 0.0 else None,
            state_preprocessor=KeyStream, state_preprocessor_kwargs={"rng": self.rng}))
        return SAC(models=self.models, memory=self.memory, observation_space=self.obs_space, state_space=None,
                   action_space=self.act_space, device=CPU, cfg=sac_cfg)

    def _mean_action(self, obs: Any) -> Any:
        """The squashed mean c + h·tanh(μ(s)) (SquashedGaussianMixin's ``mean_actions``)."""
        policy = self.skrl.policy
        loc, _ = policy.apply(policy.state_dict.params, {"observations": obs}, "policy")
        centre, half = policy._sq
        return centre + half * jnp.tanh(loc)

    def _extra_state(self) -> dict[str, Any]:
        s = self.skrl
        out: dict[str, Any] = {"entropy_coefficient": np.asarray(s._entropy_coefficient)}
        if getattr(s, "log_entropy_coefficient", None) is not None:
            out["log_entropy"] = _to_numpy(s.log_entropy_coefficient.state_dict)
        return out

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        s = self.skrl
        e = state["entropy_coefficient"]
        s._entropy_coefficient = jnp.asarray(e) if np.ndim(e) else float(e)
        if "log_entropy" in state:
            s.log_entropy_coefficient.state_dict = _from_numpy(s.log_entropy_coefficient.state_dict,
                                                               state["log_entropy"])


class TD3Agent(SkrlAgent[TD3Config]):
    """skrl's JAX TD3 (Fujimoto et al. 2018: twin critics, delayed actor, target smoothing)."""

    name = "td3"
    Config = TD3Config
    description = "reference: skrl's JAX TD3 at the TD3 paper's configuration (docs/baselines.md)"
    ROLES = ("policy", "target_policy", "critic_1", "critic_2", "target_critic_1", "target_critic_2")
    OPTIMIZERS = ("policy_optimizer", "critic_1_optimizer", "critic_2_optimizer")

    def _make_model(self, role: str) -> Any:
        _, actor, critic = self.classes
        if role in ("policy", "target_policy"):
            return actor(self.obs_space, None, self.act_space, CPU)
        return critic(self.obs_space, None, self.act_space, CPU)

    def _make_skrl_agent(self, cfg: TD3Config) -> Any:
        noises: dict[str, Any] = {}
        for kind, std in (("exploration", cfg.exploration_std), ("smooth_regularization", cfg.smooth_std)):
            if std > 0.0:
                noises[f"{kind}_noise"] = GaussianNoise
                noises[f"{kind}_noise_kwargs"] = {"mean": 0.0, "std": std, "device": CPU}
        td3_cfg = self._experiment(TD3_CFG(**self._common_cfg(cfg), policy_delay=cfg.policy_delay,
                                           smooth_regularization_clip=cfg.smooth_clip, **noises))
        agent = TD3(models=self.models, memory=self.memory, observation_space=self.obs_space, state_space=None,
                    action_space=self.act_space, device=CPU, cfg=td3_cfg)
        # both noises read the one global key at construction: give each its own
        for i, n in enumerate(("_exploration_noise", "_smooth_regularization_noise")):
            if getattr(agent, n, None) is not None:
                getattr(agent, n)._key = self._keys[len(self.ROLES) + i]
        return agent

    def _noises(self) -> dict[str, Any]:
        return {n: getattr(self.skrl, n) for n in ("_exploration_noise", "_smooth_regularization_noise")
                if getattr(self.skrl, n, None) is not None}

    def _extra_state(self) -> dict[str, Any]:
        return {"update_counter": int(self.skrl._update_counter),
                "noises": {n: (np.asarray(z._key), int(z._i)) for n, z in self._noises().items()}}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.skrl._update_counter = int(state["update_counter"])
        for n, z in self._noises().items():
            key, i = state["noises"][n]
            z._key, z._i = jnp.asarray(key), int(i)
