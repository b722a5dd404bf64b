# A tiny configuration for tests and smoke runs (seconds on one core).
seed: 0
env:
  categories: [random-drilling]
  mass: light
  n_pairs: 32
  pair_seed: 0
  unstable_penalty: 5.0
pretrain:
  tasks: 3
  epochs: 2
  batch_size: 64
  learning_rate: 3.0e-3
  pair_epochs: 30        # the pair-conditioned stability head (about a second)
  pair_batch_size: 128
  pair_learning_rate: 2.0e-3
  pair_hidden: 16
ppo:
  total_timesteps: 128
  n_envs: 1
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  hidden: 32
  keep_prior: 4.0
checkpoint_every: 64
future:
  source: labels
  max_forces: 50
  tasks: 1
  seed: 500000
  threshold: -2.0
  horizon: 3
  weight: 4.0
  stability_gain: 0.05
