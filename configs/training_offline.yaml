# Offline grasp proposer for min-regrasp seeding (bench proposer): stability heads only (per
# listed pair and pair-conditioned), then min-regrasp proposals (`bench-proposer --policy`);
# otherwise as configs/training.yaml.
seed: 0
env:
  categories: [random-drilling, tick-drilling, drilling-cutting, circle-cutting]
  mass: light            # light | heavy | kg
  n_pairs: 1024          # more pairs: the offline proposer ranks them (no online PPO)
  pair_seed: 0
  unstable_penalty: 5.0
# Stage 1: supervised stability head on the environment's exact verdicts.
pretrain:
  tasks: 160             # training tasks (seeds seed*1000 + k); labels = every pair x every force
  epochs: 60
  batch_size: 256
  learning_rate: 3.0e-3
  # The pair-conditioned stability head (policies/pair_stability.py) on the same labels: it
  # scores every candidate configuration at the pose, not only the 1,024 listed pairs, for
  # `bench proposer`'s default mode (candidates).
  pair_epochs: 6
  pair_batch_size: 4096
  pair_learning_rate: 3.0e-3
  pair_hidden: 64
# Stage 2: MaskablePPO on the online selection task.
ppo:
  total_timesteps: 0
  n_envs: 1
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  hidden: 128
  keep_prior: 12.0   # logit bonus per kept gripper: above the stability logits range, so moves dominate
checkpoint_every: 1024   # env steps between checkpoints
# Predicted-future term of the policy logits (policies.proposer.predicted_future): expected
# gripper moves to come per pair, by dynamic programming over a sample of the categories'
# forces with verdicts predicted by the stability head (no stability checks).
future:
  source: labels         # labels: exact training verdicts per category; predicted: stability head
  max_forces: 600        # most label forces per category table
  tasks: 10              # tasks per category in the force sample (seeds from `seed`)
  seed: 500000
  threshold: -2.0        # predicted stable: stability logit > threshold
  horizon: 16            # rows by dynamic programming; later ones extrapolated
  weight: 0.0            # no online future term (offline proposer only)
  stability_gain: 0.05   # revealed force's stability logits: tie-break / check order only
