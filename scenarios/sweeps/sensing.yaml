description: >-
  Sensing and actuation study (issue 17): exact signals, the figures of scenarios/sensor_noise.yaml and 4x them
  (noise, quantum, delay 4 ms), against an ideal motor, a 2 ms lag and a 10 ms lag with 2 ms dead time (all with
  the 21 rad/s speed line but the ideal one); the three controller modes on random terrain (2 cm bumps), r = 1.5 m,
  30 s, 5 seeds: 3 x 3 x 3 x 5 = 135 runs.
scenario: ../flat_turn.yaml
set:
  duration: 30
  outputs.replay_rate: 0
  terrain: {kind: random, extent: 3.5, density: 1.0, max_height: 0.02}
grid:
  fmus.ctrl.parameters.mode: [0, 1, 2]
  robot.actuator:
    - {}
    - {no_load_speed: 21.0, lag: 0.002}
    - {no_load_speed: 21.0, lag: 0.010, delay: 2}
  sensors:
    - []
    - [{connection: ctrl.rpy, kind: noise, value: 0.0044}, {connection: ctrl.rpy_rate, kind: noise, value: 0.0020},
       {connection: ctrl.q, kind: quantization, value: 0.0003835}, {connection: ctrl.dq, kind: noise, value: 0.02},
       {connection: ctrl.f_n, kind: noise, value: 1.0}, {connection: ctrl.pos, kind: noise, value: 0.001},
       {connection: ctrl.rpy, kind: delay, value: 1}, {connection: ctrl.rpy_rate, kind: delay, value: 1},
       {connection: ctrl.q, kind: delay, value: 1}, {connection: ctrl.dq, kind: delay, value: 1},
       {connection: ctrl.f_n, kind: delay, value: 1}]
    - [{connection: ctrl.rpy, kind: noise, value: 0.0176}, {connection: ctrl.rpy_rate, kind: noise, value: 0.0080},
       {connection: ctrl.q, kind: quantization, value: 0.001534}, {connection: ctrl.dq, kind: noise, value: 0.08},
       {connection: ctrl.f_n, kind: noise, value: 4.0}, {connection: ctrl.pos, kind: noise, value: 0.004},
       {connection: ctrl.rpy, kind: delay, value: 4}, {connection: ctrl.rpy_rate, kind: delay, value: 4},
       {connection: ctrl.q, kind: delay, value: 4}, {connection: ctrl.dq, kind: delay, value: 4},
       {connection: ctrl.f_n, kind: delay, value: 4}]
seeds: {start: 0, count: 5}
seed_path: seed
