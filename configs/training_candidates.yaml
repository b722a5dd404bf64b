# The online candidate selector (forceplan.training.candidates parses this into the
# frozen SelectorConfig; `forceplan train --config configs/training_candidates.yaml`).
# It plays forceplan/BaxterForceSequence-v3 and starts uniform over the candidates.
selector: candidates
seed: 0
env:
  id: forceplan/BaxterForceSequence-v3
  categories: [random-drilling, tick-drilling, drilling-cutting, circle-cutting]
  mass: light
# Behaviour cloning, only with `forceplan train --pretrain DIR` (a Minari dataset of
# -v3 expert episodes: forceplan dataset --env forceplan/BaxterForceSequence-v3).
clone:
  epochs: 20
  batch_size: 256
  learning_rate: 1.0e-3
# MaskablePPO on the train split, one SubprocVecEnv worker per core; SB3's defaults
# (2,048 steps per update, 64 per minibatch, 10 epochs, gamma 0.99, no entropy bonus),
# which trained the stock MultiInputPolicy well on -v2 and -v3.
ppo:
  total_timesteps: 50000
  n_envs: 2
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  hidden: 64
