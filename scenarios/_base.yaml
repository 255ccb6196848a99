# Shared by every shipped scenario: the paper's gait (section V) and the run set-up. Tune controller parameters
# here (one source of truth); a scenario file only states what differs.
duration: 60.0
seed: 0
robot:
  detector: dart
steps:
  communication: 0.001   # s, the controller's 1 ms sample time
  plant: 0.001           # s, DART time step
fmus:
  ctrl:
    parameters:
      stride: 0.10       # l_f (m)
      foot_height: 0.08  # h_f (m)
      period: 1.0        # T (s)
      radius: 1.5        # r (m)
      turn_dir: 1        # +1 left
outputs:
  interval: 0.01
