description: >-
  Robustness study: 200 seeded random terrains with bumps up to 2 cm (the paper's) and 200 up to 3 cm,
  r = 1.5 m left turn, for the three controller modes (1200 runs of 60 s). Shorter:
  --set duration=20 and/or --limit N (runs are seed-major: --limit 120 = the first 20 seeds, all 6 combinations).
scenario: ../flat_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.radius: 1.5
  terrain: {kind: random, extent: 3.5, density: 1.0}
grid:
  fmus.ctrl.parameters.mode: [0, 1, 2]
  terrain.max_height: [0.02, 0.03]
seeds: {start: 0, count: 200}
