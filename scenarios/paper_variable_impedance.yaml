description: "Paper Fig. 18(b): variable impedance (mode 1), r = 1.5 m turn on the irregular terrain"
base: _paper_base.yaml
fmus:
  ctrl:
    parameters:
      mode: 1
