# The paper's irregular terrain (Fig. 17): four low boxes around the r = 1.5 m circle (radius and direction are
# taken from the controller's radius and turn_dir).
base: _base.yaml
terrain:
  kind: paper
