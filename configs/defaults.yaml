# forceplan defaults. Every number here is read by planner.config into frozen
# dataclasses; library code never sees this dict.

board:
  # The paper's rigid foam board (Sec. IV) is not dimensioned there; we pick
  # 0.60 x 0.40 x 0.02 m.
  box: {size: [0.60, 0.40, 0.02]}
  disc: {size: [0.25, 0.02]}          # radius, thickness [m]
  # Masses [kg]. light: rigid foam board, 0.6*0.4*0.02 m at ~21 kg/m^3, light
  # enough that one gripper holds it against gravity at many poses (Sec. IV-B).
  # heavy: 0.4 kg. From 0.2 kg up no single grip holds the board at x (none of
  # the ~200 arm states per arm), so every regrasp needs an intermediate pose
  # (vertical board, Fig. 9), as the paper's heavy object does. 0.4 kg is the
  # heaviest, in 0.1 kg steps, at which every generated Table II task (10 per
  # category, seed 0) has a plan at all: at 0.5 kg 2 of 30 and at 1.0 kg 10 of 30
  # are proved infeasible (a drill near a short edge: two grippers cannot hold both
  # the weight alone and weight + drill). `python benchmarks/feasible_mass.py`.
  masses: {light: 0.1, heavy: 0.4}
  default_mass: light

# The desired object pose x in `base` [x y z qx qy qz qw]: board horizontal in
# front of the robot. Chosen by measuring coverage (`forceplan bench coverage`):
# at [0.62, 0, 0.15] every drill point of the box board (5 cm inside the edge) is
# resisted by some sampled reachable configuration, 98% of the disc board, and 76%
# of 60 N cuts in 8 directions (box); at [0.70, 0, 0.05]: 100%, 88%, 58%.
pose: [0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0]

# Where layer 1 may place the board when it chooses the pose (`forceplan plan
# --choose-pose`, `pose: auto` in a task file; a task's own `pose_region` overrides
# any of these keys). In `base` (Baxter's pedestal top, about 0.9 m above the floor):
# the board 0.50-0.62 m in front of the robot, 0.95-1.05 m above the floor, turned
# up to 30 deg, its far edge raised by up to 30 deg (a drafting-table slope): where
# a person standing in front of the robot drills and cuts at about elbow height.
# 30 deg rather than 20: circle cuts of 50-60 N along the board's x axis near its
# near edge are resisted at no pose of the 20 deg region (3 of 40 circle-cutting
# tasks, seed 0), and are at x 0.50 m, z 0.05 m, far edge raised 30 deg.
# Orientation R = Rz(yaw) Ry(tilt): yaw about the vertical, tilt about base y
# (tilt < 0 raises the far edge).
pose_region:
  position_min: [0.50, -0.10, 0.05]
  position_max: [0.62, 0.10, 0.15]
  yaw_deg: [-30.0, 30.0]
  tilt_deg: [-30.0, 0.0]

pose_search:
  # Candidate poses per axis of the region, evenly spaced (1: the middle): 2 x 1 x
  # 2 x 1 x 3 = 12 poses (tilt 0, -15, -30 deg), the default pose among them. The
  # planner screens each with the grasp-only bounds, then runs min-regrasp at the
  # screened poses best bound first, until the best found beats every remaining
  # bound (the choice of a search of all: all forces resisted, fewest gripper
  # moves, largest stability margin, first in grid order). With the far edge
  # raised by 30 deg at x = 0.50 m every circle-cutting task of seed 0 (40) has a
  # pose; with the 20 deg region, 37. IK of each candidate pose is cached on disk,
  # so only the first task at a pose pays for it.
  grid: {x: 2, y: 1, z: 2, yaw: 1, tilt: 3}

grasps:
  # [m] between grasp points along the edge / rim. 3 cm with yaws 0 and +-45 deg: 348
  # grasps, 39,006 reachable, collision-free pairs at the default pose (the whole set
  # layer 1 searches; Table I min-regrasp 5.0 / 1.2 / 1.8 at seed 31). Finer spacing or
  # more yaws grow the pairs with the square of the grasps, and layer-1 time with them:
  # yaws [-45, -22.5, 0, 22.5, 45] give 115,910 pairs (raise layer1.max_exhaustive),
  # 0.0-0.1 fewer moves for 3x the layer-1 time (docs/results/README.md).
  spacing: 0.03
  corner_margin: 0.04      # [m] no grasp point closer than this to a corner
  yaws_deg: [-45.0, 0.0, 45.0]   # approach yaw within the board plane
  flips: [1, -1]           # sign of gripper y along the board normal
  min_separation: 0.12     # [m] two grippers' grasp points at least this far apart

# Grasp wrench box in the gripper frame (Sec. IV): [Fx Fy Fz Mx My Mz] in N, N·m.
wrench_box:
  limits: [13.0, 40.0, 13.0, 0.3, 0.05, 0.1]
  palm_push: 100.0         # Fz the gripper may exert when the load pushes into the palm

ik:
  max_iterations: 200
  tolerance: 1.0e-4        # [m] / [rad] pose error
  damping: 1.0e-3
  restarts: 12
  max_solutions: 3         # distinct solutions kept per (pose, grasp)
  distinct_threshold: 0.3  # [rad] joint-space distance for two solutions to count as distinct

layer1:
  # Layer 1 takes every reachable, collision-free grasp pair at the pose (then
  # min-regrasp is the exact optimum over the grasp candidates) when there are at
  # most max_exhaustive of them; above that it samples `samples` of them, and the
  # plan records `exhaustive: false`. An explicit --samples always samples.
  # 80,000: every pose of the default pose_region grid is searched whole (the
  # largest, x 0.50, z 0.05, far edge raised 30 deg: 74,802 pairs); layer 1 over
  # 39,006 pairs x 40 forces takes about 1.6 s.
  max_exhaustive: 80000
  samples: 1500            # grasp-pair samples (configurations) where the set is sampled

tasks:
  drill_force: [10.0, 15.0]      # [N], normal into the board (Sec. IV)
  cut_force: [30.0, 60.0]        # [N], tangential to the cut (Sec. IV)
  edge_margin: 0.05              # [m] forces at least this far inside the board edge
  random_drilling: {drills: 10}
  tick_drilling: {drills: 40}    # along two random segments meeting at a point
  drilling_cutting: {drills: 4, cut_samples: 6, cut_length: [0.15, 0.30]}
  # A cut is a straight line; the paper does not say how many force samples it is.
  # We sample it at 6 points (every 3-5 cm along a 15-30 cm cut).
  circle_cutting: {forces: 16, radius: [0.08, 0.14]}
  disc_drilling: {drills: 40, radius: [0.10, 0.18]}

# Plausibility limits of task and plan files: anything outside is refused as
# malformed before planning starts (no grasp generation for a 100 m board).
limits:
  task_file_bytes: 1048576       # 1 MiB: 10,000 forces in flow YAML are ~0.8 MiB
  plan_file_bytes: 67108864      # 64 MiB: the default task planned with motion is ~0.5 MiB
  nesting_depth: 64              # brackets / indentation levels (a plan needs 9)
  box_side: [0.05, 2.0]          # [m] box x and y: what two arms can hold
  disc_radius: [0.05, 1.0]       # [m]
  # [m] the Baxter gripper's two prismatic fingers travel 0.020833 m each
  # (URDF l_gripper_l_finger_joint), so it closes on boards up to ~0.04 m thick.
  thickness: [0.001, 0.04]
  mass: 20.0                     # [kg] (0, mass]
  force: 1000.0                  # [N] largest |force| of a task force
  torque: 100.0                  # [N·m] largest |torque| of a task force
  forces: 10000                  # most forces in one task
  workspace: 3.0                 # [m] largest |x|, |y|, |z| of an object pose in `base`
  text_length: 200               # [characters] name, category, planner

# Planning budgets [s] (wall clock; the regrasp layers also count their own work in
# validity checks, below, so that plans do not depend on the machine's speed).
planning:
  time_limit: 300          # forceplan plan, with motion: the whole call
  bench_time_limit: 120    # forceplan bench timing: each task

# The regrasp layers (Alg. 1 layers 2-4): forceplan.planner.regrasp.types.RegraspOptions
# documents each option.
regrasp:
  intersection_samples: 8        # m, stable samples per intersection (SampleIntersection)
  pose_tries: 256                # object poses drawn at most per intersection
  extra_grasps: 6                # sampled unimanual grasps per arm added to the grasp graph
  max_graph_attempts: 4          # grasp-graph searches per regrasp (PlanRegrasp)
  rrt_checks: 1000               # validity checks one OMPL solve may spend
  rrt_retries: 2                 # OMPL solves per joint-space query
  closed_chain_rrt: false        # plan closed chains with OMPL when the straight line fails
  approach_depth: 0.05           # [m] retreat / approach along the gripper's approach axis
  workspace_lo: [0.25, -0.75, -0.05]   # [m] object-position sampling box in `base`
  workspace_hi: [1.05, 0.75, 0.75]
  max_joint_jump: 0.1            # [rad] between tracked closed-chain states
  max_barren_releases: 3         # release poses in a row without a state at the next grasp
  limit_avoidance: 0.05          # null-space gain toward the joint ranges' middle
  release_penalty: 1.01          # [gripper moves] a release whose holder cannot hold alone
  regrasp_checks: 20000          # budget of one regrasp in validity checks
  cbirrt_checks: 600             # budget of the joint-space CBiRRT (0: off)
  release_filter_rounds: 0       # layered searches the release filter may reject (0: off)
  release_filter_penalty: 2.0    # [gripper moves] added to each ruled-out release
  failure_penalty: 2.0           # [gripper moves] added to the blamed end of a failed regrasp
  holder_failure_penalty: 2.0    # [gripper moves] added to a holder whose first release failed
  success_weight: 0.5            # [moves per log-odds] learned regrasp-success prior where no grip holds alone at x (0: hand-set costs)
  max_config_failures: 3         # failed regrasps blamed on a configuration before removal
  max_extra_releases: 1          # releases beyond the shortest grasp sequence's (null: no bound)
  regrasp_projections: 6         # regrasp states projected onto the holding manifold
  release_filter_min_pass: 0.2   # the filter stops below this pass rate
  release_projections: 6         # release states projected onto the holding manifold
  execution_weight: 0.0          # [moves / s] weigh moves by expected arm travel too (0: moves only)
  moves_first: true              # fewest gripper moves first; the penalties only break ties
  moves_first_failures: 3        # failed regrasps after which the penalties count at face value
  both_move_penalty: 1.0         # [gripper moves] a regrasp that moves both grippers at once
  cover_samples: 32              # pairs added per force the samples leave unresisted (0: none)
  cover_rounds: 3                # times per task the samples are completed again after removals

# Time parameterisation of the regrasp trajectories (TOPP-RA):
# forceplan.planner.regrasp.timing.TimingOptions documents each option. Velocity limits
# are the URDF's (1.5 rad/s s0..e1, 4.0 rad/s w0..w2). Rethink publishes no joint
# acceleration limits for Baxter (its URDF and baxter_moveit_config give none we could
# cite), so these are conservative assumptions, not measurements: about 1.3 s to reach
# full speed at the shoulder and elbow, 1 s at the wrist.
timing:
  acceleration_limits: [1.2, 1.2, 1.2, 1.2, 4.0, 4.0, 4.0]   # [rad/s^2] s0 s1 e0 e1 w0 w1 w2
  gripper_s: 1.0                 # [s] one gripper opening or closing between segments (assumed)
  grid_refine: 2                 # TOPP-RA grid points per waypoint interval
  max_slowdown: 32.0             # largest time scale tried for the grip's wrench box
  slowdown_tolerance: 0.02       # relative precision of the smallest passing time scale
  verify_tolerance: 0.05         # relative slack of the finite-difference limit checks
