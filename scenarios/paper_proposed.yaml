description: "Paper Fig. 18(c): proposed, variable impedance + geometric compensation (mode 2), r = 1.5 m turn on the irregular terrain"
base: _paper_base.yaml
fmus:
  ctrl:
    parameters:
      mode: 2
