description: >-
  Turning envelope of the proposed controller on flat ground: both directions, r from 0.75 m to 5 m, the paper's
  stride and twice it (16 runs of 60 s). The README's turning table: `scripts/turning_table.sh`.
scenario: ../flat_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
grid:
  fmus.ctrl.parameters.turn_dir: [1, -1]
  fmus.ctrl.parameters.radius: [0.75, 1.5, 3.0, 5.0]
  fmus.ctrl.parameters.stride: [0.1, 0.2]
