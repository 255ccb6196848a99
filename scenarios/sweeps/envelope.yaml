description: >-
  Turning envelope of the proposed controller (mode 2), the evaluation set: r in {0.75, 1, 1.5, 2, 3, 5, 8} m, both
  directions, the paper's stride and twice it, flat ground and random terrains with bumps up to 2 cm and 3 cm
  (evaluation seeds 0-4 of each; a 12 m x 12 m square, 1 box per m2), each run with the stepwise compensation on
  and off (616 runs of 60 s, what the README's table measured). Runs are terrain-major (flat, then 2 and 3 cm of
  seed 0, of seed 1, ...): --limit 280 keeps flat and seeds 0-1. The tuning used other radii (0.6, 0.9, 2.5,
  6.5 m) and seeds (1000-1002; envelope_tuning.yaml). The table: `bash scripts/envelope.sh`.
scenario: ../flat_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
grid:
  terrain:
    - {kind: flat}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 0}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 0}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 1}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 1}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 2}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 2}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 3}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 3}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 4}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 4}
  fmus.ctrl.parameters.radius: [0.75, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0]
  fmus.ctrl.parameters.turn_dir: [1, -1]
  fmus.ctrl.parameters.stride: [0.1, 0.2]
  fmus.ctrl.parameters.comp_enable: [1, 0]
