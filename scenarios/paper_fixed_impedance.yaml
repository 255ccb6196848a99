description: "Paper Fig. 18(a): fixed impedance (mode 0), r = 1.5 m turn on the irregular terrain"
base: _paper_base.yaml
fmus:
  ctrl:
    parameters:
      mode: 0
