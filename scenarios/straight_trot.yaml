description: "Straight trot on flat ground (turn_dir 0): heading and lateral drift"
base: _base.yaml
terrain:
  kind: flat
fmus:
  ctrl:
    parameters:
      mode: 2
      turn_dir: 0
