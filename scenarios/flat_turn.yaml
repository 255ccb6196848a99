description: "r = 1.5 m left turn on flat ground, proposed controller (mode 2)"
base: _base.yaml
terrain:
  kind: flat
fmus:
  ctrl:
    parameters:
      mode: 2
