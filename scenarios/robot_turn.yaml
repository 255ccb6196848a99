description: "r = 2.5 body lengths left turn on flat ground from the robot's scaled defaults alone (proposed, mode 2)"
# No base: every controller parameter is the robot's default (scaled from its description; `quadturn robot show`),
# the turn is in the robot's units (relative: r = 2.5 L, L its fore-to-hind hip distance) and the terrain is the
# default flat ground. The robot studies (sweeps/robots_*.yaml) vary robot, relative.radius, relative.stride and
# relative.terrain on it; a field given both ways (relative.radius and fmus.ctrl.parameters.radius) is an error.
duration: 60.0
robot:
  model: hunter
relative:
  radius: 2.5
fmus:
  ctrl:
    parameters:
      turn_dir: 1
