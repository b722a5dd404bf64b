# The online candidate selector (forceplan.training.candidates parses this into the
# frozen SelectorConfig; `forceplan train --config configs/training_candidates.yaml`).
# It plays forceplan/BaxterForceSequence-v2 and starts uniform over the candidates.
selector: candidates
seed: 0
env:
  id: forceplan/BaxterForceSequence-v2
  categories: [random-drilling, tick-drilling, drilling-cutting, circle-cutting]
  mass: light
# Behaviour cloning, only with `forceplan train --pretrain DIR` (a Minari dataset of
# -v2 expert episodes: forceplan dataset --env forceplan/BaxterForceSequence-v2).
clone:
  epochs: 20
  batch_size: 256
  learning_rate: 1.0e-3
# MaskablePPO on the train split, one SubprocVecEnv worker per core.
ppo:
  total_timesteps: 100000
  n_envs: 2
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 1.0            # the episode's gripper moves, undiscounted
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  hidden: 64
