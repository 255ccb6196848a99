# Shared by every shipped scenario: the run set-up and the paper's turn (section V); a scenario file only states
# what differs.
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
      radius: 1.5        # r (m)
      turn_dir: 1        # +1 left
      # The gait (l_f = 0.1 m, h_f = 0.08 m, T = 1 s) and every tuned parameter are the controller FMU's defaults
      # for the default robot (quadturn/controller/variables.py, tuned in DART in issues 6 and 13, the same in all
      # three paper modes); another robot's FMU has them scaled from its description (README "Your robot"). A
      # scenario states one only to change it.
outputs:
  interval: 0.01
