# The default task of `forceplan plan` (the README's quick start): four drills
# and one straight cut on the light 0.60 x 0.40 m board, at the default pose.
# Drawn by `planner.taskgen.generate_task('drilling-cutting', default_rng(2018))`.
object: {shape: box, size: [0.60, 0.40, 0.02], mass: 0.1, com: [0, 0, 0]}
pose: [0.62, 0.0, 0.15, 0, 0, 0, 1]
start: null
forces:
  - {kind: drill, point: [-0.0063, -0.0962, 0.01], force: [0.0, 0.0, -14.5531]}
  - {kind: drill, point: [0.246, -0.1083, 0.01], force: [0.0, 0.0, -10.9154]}
  - {kind: drill, point: [0.2275, 0.0347, 0.01], force: [0.0, 0.0, -11.2723]}
  - {kind: drill, point: [0.1436, 0.0644, 0.01], force: [0.0, 0.0, -14.6594]}
  - {kind: cut, point: [-0.0825, 0.0519, 0.01], force: [26.0336, 22.3295, 0.0]}
  - {kind: cut, point: [-0.0597, 0.0715, 0.01], force: [26.0336, 22.3295, 0.0]}
  - {kind: cut, point: [-0.0368, 0.0911, 0.01], force: [26.0336, 22.3295, 0.0]}
  - {kind: cut, point: [-0.014, 0.1107, 0.01], force: [26.0336, 22.3295, 0.0]}
  - {kind: cut, point: [0.0089, 0.1303, 0.01], force: [26.0336, 22.3295, 0.0]}
  - {kind: cut, point: [0.0317, 0.1499, 0.01], force: [26.0336, 22.3295, 0.0]}
