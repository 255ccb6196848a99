description: >-
  Turning envelope per robot (issue 28), the evaluation set, in each robot's own units: hunter, a1, solo12 and
  anymal_c x r in {1.5, 2.5, 5, 10} body lengths L (fore-to-hind hip distance) x both directions x the robot's
  default stride and 1.5x it x flat ground and random boxes up to 4 % and 6 % of its stance height (evaluation
  seeds 0-1) x the stepwise compensation on and off: 640 runs of 60 s of the proposed controller from the robots'
  scaled defaults (scenarios/robot_turn.yaml). Runs are terrain-major (flat, then 4 and 6 % of seed 0, of seed
  1), then robot: --limit 128 keeps flat ground for every robot, --limit 384 adds seed 0. Tuning:
  robots_tuning.yaml (other radii and seeds). The table per robot: `bash scripts/robots_envelope.sh`.
# anymal_c runs with robot.collision: feet_and_trunk (its leg meshes out of the collision set: real-time factor 9.3
# against 3.1-3.6 with every shape, 10 s turn at r = 2.5 L). solo12 runs with robot.collision: primitives (its
# description's foot spheres and trunk box): with its mesh feet DART's step is about 60x slower (real-time factor
# 0.2 against 14). The field: 21 L half side (a 60 s run at 1.5x
# the stride covers up to about 45 L of arc: on the r = 10 L circle it stays within 20 L of the start), boxes of
# 0.17-0.83 L a side, 0.36 per L^2 and flat within 1 L of the start (HUNTER's envelope field, 0.1-0.5 m and
# 1 box per m^2 within 0.6 m, in L = 0.6 m); the plant collides only with the boxes near the feet (issue 34).
scenario: ../robot_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
grid:
  relative.terrain:
    - {kind: flat}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 0}
    - {kind: random, max_height: 0.06, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 0}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1}
    - {kind: random, max_height: 0.06, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1}
  robot:
    - {model: hunter}
    - {model: a1}
    - {model: solo12, collision: primitives}
    - {model: anymal_c, collision: feet_and_trunk}
  relative.radius: [1.5, 2.5, 5, 10]
  fmus.ctrl.parameters.turn_dir: [1, -1]
  relative.stride: [1, 1.5]
  fmus.ctrl.parameters.comp_enable: [1, 0]
