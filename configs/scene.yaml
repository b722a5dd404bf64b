# Scene obstacles of the regrasp motion planner (planner/model/collision.py) and of
# the MuJoCo renderer. Frame: the robot's `base` (SI units).
# Each obstacle is an axis-aligned box: centre [x y z] and full size [sx sy sz].
# The table the robot stands at: its top is at z = -0.10, 0.25 m below the
# board's default pose (configs/defaults.yaml: z = 0.15), reaching from 0.45 m
# to 1.25 m in front of the robot.
obstacles:
  - name: table
    kind: box
    center: [0.85, 0.0, -0.45]
    size: [0.80, 1.40, 0.70]
