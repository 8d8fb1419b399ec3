"""PPO configuration: every field a number someone may want to change.

Defaults carry over the public Cassie framework's settings (roadrunner's
pretrained clock policy: LSTM 64,64, std 0.13 fixed, gamma = lambda = 0.95,
Adam 3e-4 with eps 1e-6, 5 epochs, clip 0.2, KL stop 0.02, gradient norm
0.05, mirror coefficient 1, no entropy bonus). What differs is the batch
shape, sized for a 2-core machine rather than 80 Ray workers; see
`samples_per_iteration`.
"""

import dataclasses
from typing import Optional


@dataclasses.dataclass
class PPOConfig:
  """Recurrent PPO settings.

  Attributes:
    core: 'lstm' (recurrent) or 'mlp' (feed-forward with the same layer
      sizes; used to show what memory buys).
    hidden_sizes: widths of the actor's stacked layers (LSTM layers for
      'lstm'); the public framework used (64, 64).
    critic_hidden_sizes: the same for the separate critic network.
    learn_std: False keeps the Gaussian's std fixed at `init_std` (the
      framework's choice); True learns a state-independent log-std.
    init_std: the (initial) standard deviation of every action dimension, in
      radians of PD target.
    std_scales: per-action multipliers of `init_std` (empty: all 1). The
      visual clock actions are set afresh every step, so noise on the phase
      offset shifts the right leg's clock by that much each step; a scale
      below 1 there keeps the exploration on the joints from jolting it.
    noise_correlation: the exploration noise's correlation from one control
      step to the next, rho in [0, 1). 0 is white noise. Above 0 it is an
      AR(1) process, e_t = rho e_(t-1) + sqrt(1 - rho^2) xi_t, drawn afresh
      at each episode's first step: each step's noise is still N(0, 1), so
      the Gaussian's log-probability stays that of the step's action (the
      marginal, as colored-noise PPO does; Hollenstein et al. 2024), but a
      push lasts ~1 / (1 - rho) steps instead of averaging out through the
      PD-driven legs within one.
    residual_init_std: std of a residual actor's output-layer weights at
      initialisation (0: exactly zero, so the composition starts as its
      base exactly but the layers below get no gradient at first).
    min_log_std: lower clamp of a learned log-std.
    max_log_std: upper clamp of a learned log-std.
    normalize_observations: standardise inputs with running statistics
      (saved with the parameters). The framework effectively did not; we do,
      because the robot state mixes quaternions and joint velocities of very
      different scales.
    observation_clip: standardised inputs are clipped to +-this.
    num_envs: environments stepped in parallel, spread over the worker
      processes. Fixed here rather than derived from the core count, so a run
      is the same on any machine; 32 keeps 2 to 16 workers busy (several
      environments per worker hide the policy call and the pipes).
    rollout_length: control steps per environment per iteration (32 x 512
      = 16384 samples per iteration, a third of the framework's 50,000, to
      learn every ~20 s on 2 cores). Every
      iteration starts all environments from fresh, seeded episodes, so a
      run is a pure function of its seed and resumes exactly.
    sequence_mode: how the rollout is cut for backpropagation through time.
      'chunks': fixed windows of `sequence_length` steps that run across
      episode boundaries (reset flags zero the LSTM state inside), each
      starting from the LSTM state stored while acting. 'episodes': one
      sequence per episode from a zero state, padded to `sequence_length`
      (the framework's way). See BUILD_NOTES for the measurement behind the
      default.
    sequence_length: steps per training sequence: the window length for
      'chunks' (must divide `rollout_length`), or the padded length for
      'episodes' (at least the longest episode plus one).
    discount: gamma.
    gae_lambda: lambda of generalised advantage estimation.
    learning_rate: Adam step size of the actor.
    critic_learning_rate: Adam step size of the critic.
    adam_eps: Adam's epsilon.
    num_epochs: passes over each rollout.
    num_minibatches: minibatches per epoch (over sequences).
    clip_epsilon: PPO's ratio clipping range.
    value_cost: weight of the value loss 0.5 (R - V)^2. Actor and critic have
      separate parameters and optimisers, so this only rescales the critic's
      raw gradient before clipping.
    entropy_cost: weight of the entropy bonus (0: with a fixed std the
      entropy is constant anyway).
    mirror_cost: weight of the mirror-symmetry loss 4 * mean (mu(s) -
      M_a mu(M_s s))^2; used only when the environment has mirror maps.
    max_grad_norm: each network's gradient is clipped to this global norm.
    target_kl: a trust region: once the KL(old || new) measured on a fresh
      minibatch exceeds this, the step that crossed it is undone and the
      rest of the iteration is skipped; None disables.
    adaptive_kl: target of an adaptive actor learning rate (None: fixed).
      After each iteration the rate is divided by 1.5 if the iteration's KL
      (over the whole rollout) exceeded twice the target, and multiplied by
      1.5 if it stayed under half of it, within [1e-5, 1e-2] (the
      massively-parallel legged-locomotion recipe). The rate is saved with
      the learner, so a resumed run goes on with it.
    normalize_advantages: standardise advantages over the whole rollout.
    value_scale: the critic's head predicts value / value_scale. A fresh
      critic's outputs start near 0 and Adam moves them by about the
      learning rate per step, while returns at gamma 0.99 run to ~60: a
      scale near 1 / (1 - gamma) lets it reach them in a few iterations
      instead of tens (1: the framework's plain head).
    critic_warmup_iterations: iterations at the start of a run in which
      only the critic learns (the actor's parameters and Adam state stay as
      they are): a residual on a frozen base then collects the base's own
      rollouts while its critic learns their values.
  """
  core: str = 'lstm'
  hidden_sizes: tuple[int, ...] = (64, 64)
  critic_hidden_sizes: tuple[int, ...] = (64, 64)
  learn_std: bool = False
  init_std: float = 0.13
  std_scales: tuple[float, ...] = ()
  noise_correlation: float = 0.0
  residual_init_std: float = 1e-3
  min_log_std: float = -3.0
  max_log_std: float = 0.5
  normalize_observations: bool = True
  observation_clip: float = 10.0
  num_envs: int = 32
  rollout_length: int = 512
  sequence_mode: str = 'chunks'
  sequence_length: int = 64
  discount: float = 0.95
  gae_lambda: float = 0.95
  learning_rate: float = 3e-4
  critic_learning_rate: float = 3e-4
  adam_eps: float = 1e-6
  num_epochs: int = 5
  num_minibatches: int = 8
  clip_epsilon: float = 0.2
  value_cost: float = 1.0
  entropy_cost: float = 0.0
  mirror_cost: float = 1.0
  max_grad_norm: float = 0.05
  target_kl: Optional[float] = 0.02
  adaptive_kl: Optional[float] = None
  normalize_advantages: bool = True
  value_scale: float = 1.0
  critic_warmup_iterations: int = 0

  @property
  def samples_per_iteration(self) -> int:
    """Control steps collected per iteration (all environments together)."""
    return self.num_envs * self.rollout_length

  def validate(self) -> None:
    """Raises ValueError naming the first inconsistent field."""
    if self.core not in ('lstm', 'mlp'):
      raise ValueError(f"core must be 'lstm' or 'mlp', got {self.core!r}")
    if self.sequence_mode not in ('chunks', 'episodes'):
      raise ValueError(
          "sequence_mode must be 'chunks' or 'episodes', got "
          f'{self.sequence_mode!r}')
    for name in ('num_envs', 'rollout_length', 'sequence_length', 'num_epochs',
                 'num_minibatches'):
      if getattr(self, name) < 1:
        raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
    if not self.hidden_sizes or not self.critic_hidden_sizes:
      raise ValueError('hidden_sizes and critic_hidden_sizes must be non-empty')
    if self.sequence_mode == 'chunks':
      if self.rollout_length % self.sequence_length:
        raise ValueError(
            f'sequence_length ({self.sequence_length}) must divide '
            f'rollout_length ({self.rollout_length})')
      num_sequences = (self.num_envs * self.rollout_length
                       // self.sequence_length)
      if num_sequences % self.num_minibatches:
        raise ValueError(
            f'num_minibatches ({self.num_minibatches}) must divide the '
            f'{num_sequences} sequences of a rollout')
    if not 0.0 <= self.discount <= 1.0 or not 0.0 <= self.gae_lambda <= 1.0:
      raise ValueError('discount and gae_lambda must lie in [0, 1]')
    if self.init_std <= 0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')
    if any(not scale > 0 for scale in self.std_scales):
      raise ValueError(f'std_scales must all be > 0, got {self.std_scales}')
    if not 0.0 <= self.noise_correlation < 1.0:
      raise ValueError(f'noise_correlation must lie in [0, 1), got {self.noise_correlation}')
    if self.residual_init_std < 0:
      raise ValueError(f'residual_init_std must be >= 0, got {self.residual_init_std}')
    if self.adaptive_kl is not None and not self.adaptive_kl > 0:
      raise ValueError(f'adaptive_kl must be > 0 or None, got {self.adaptive_kl}')
    if not self.value_scale > 0:
      raise ValueError(f'value_scale must be > 0, got {self.value_scale}')
    if self.critic_warmup_iterations < 0:
      raise ValueError('critic_warmup_iterations must be >= 0, got '
                       f'{self.critic_warmup_iterations}')

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)

  @classmethod
  def from_dict(cls, values: dict) -> 'PPOConfig':
    """Builds a config from a dict, refusing unknown fields by name."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
      raise ValueError(f'unknown PPOConfig fields: {unknown}')
    values = dict(values)
    for name in ('hidden_sizes', 'critic_hidden_sizes'):
      if name in values:
        values[name] = tuple(int(v) for v in values[name])
    if 'std_scales' in values:
      values['std_scales'] = tuple(float(v) for v in values['std_scales'])
    return cls(**values)
