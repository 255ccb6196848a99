description: >-
  The tuning set of the stepwise compensation (issue 13), disjoint from envelope.yaml's evaluation set: radii 0.6,
  0.9, 2.5 and 6.5 m, both directions, the paper's stride and twice it, flat ground and random terrains of seeds
  1000 (2 and 3 cm bumps) and 1001 (3 cm), compensation on (64 runs of 60 s). Tune with
  `quadturn sweep scenarios/sweeps/envelope_tuning.yaml --set fmus.ctrl.parameters.comp_gain=...`; report on
  envelope.yaml.
scenario: ../flat_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
grid:
  terrain:
    - {kind: flat}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.02, seed: 1000}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 1000}
    - {kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: 1001}
  fmus.ctrl.parameters.radius: [0.6, 0.9, 2.5, 6.5]
  fmus.ctrl.parameters.turn_dir: [1, -1]
  fmus.ctrl.parameters.stride: [0.1, 0.2]
