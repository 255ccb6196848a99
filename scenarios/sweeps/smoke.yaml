description: "Smoke sweep for tests: 3 s runs, the three controller modes on flat ground and on one random terrain"
scenario: ../flat_turn.yaml
set:
  duration: 3
  outputs.interval: 0.02
grid:
  fmus.ctrl.parameters.mode: [0, 1, 2]
  terrain: [{kind: flat}, {kind: random, seed: 5, max_height: 0.03, density: 4.0, clear_radius: 0.3}]
