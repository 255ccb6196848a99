description: >-
  The tuning set of the robot studies (issue 28), disjoint from robots_envelope.yaml's evaluation set: the same
  robots, strides, directions, terrains in robot units and compensation on/off, on the tuning radii r in
  {2, 3.5, 7} body lengths L and random terrains of seeds 1000-1001 (480 runs of 60 s). Tune the scaling rules
  on this file only; report on robots_envelope.yaml. Runs are terrain-major, then robot: --limit 96 keeps flat
  ground for every robot. The table: `bash scripts/robots_envelope.sh --sweep scenarios/sweeps/robots_tuning.yaml`.
# anymal_c with robot.collision: feet_and_trunk (leg meshes out: about 3x faster); solo12 with robot.collision:
# primitives (mesh feet: a DART step about 60x slower). The field as in
# robots_envelope.yaml.
scenario: ../robot_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
grid:
  relative.terrain:
    - {kind: flat}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1000}
    - {kind: random, max_height: 0.06, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1000}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1001}
    - {kind: random, max_height: 0.06, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1001}
  robot:
    - {model: hunter}
    - {model: a1}
    - {model: solo12, collision: primitives}
    - {model: anymal_c, collision: feet_and_trunk}
  relative.radius: [2, 3.5, 7]
  fmus.ctrl.parameters.turn_dir: [1, -1]
  relative.stride: [1, 1.5]
  fmus.ctrl.parameters.comp_enable: [1, 0]
