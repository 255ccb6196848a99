description: >-
  The paper's three modes per robot (issue 28): fixed impedance, variable impedance and proposed (modes 0, 1, 2)
  on the paper's irregular terrain (Fig. 17) scaled to each robot: the tallest of its four bumps 4 % of the
  robot's stance height (the others in the paper's proportions), each bump 0.667 L along the path and 1.167 L
  across it (HUNTER's 0.4 x 0.7 m in L = 0.6 m), on the r = 2.5 L left turn (HUNTER's r = 1.5 m): hunter, a1,
  solo12, anymal_c x 3 modes x 4 evaluation placements (48 runs of 60 s). The paper's terrain has no seed: the
  evaluation "seeds" 0-3 are four placements of the bumps along the circle, the first bump at 30, 40, 50 and 60
  degrees of travel from the start (the paper's is 45; at most 60 keeps the last bump 30 degrees, about 1.3 L,
  behind the start). Runs are placement-major: --limit 12 keeps the first placement for every robot and mode.
  The table: `bash scripts/robots_paper.sh`.
# anymal_c with robot.collision: feet_and_trunk (leg meshes out: about 3x faster); solo12 with robot.collision:
# primitives (mesh feet: a DART step about 60x slower).
scenario: ../robot_turn.yaml
set:
  duration: 60
  relative.radius: 2.5
  fmus.ctrl.parameters.turn_dir: 1
grid:
  relative.terrain:
    - {kind: paper, bump_height: 0.04, bump_length: 0.667, bump_width: 1.167, first_angle: 0.523599}
    - {kind: paper, bump_height: 0.04, bump_length: 0.667, bump_width: 1.167, first_angle: 0.698132}
    - {kind: paper, bump_height: 0.04, bump_length: 0.667, bump_width: 1.167, first_angle: 0.872665}
    - {kind: paper, bump_height: 0.04, bump_length: 0.667, bump_width: 1.167, first_angle: 1.047198}
  robot:
    - {model: hunter}
    - {model: a1}
    - {model: solo12, collision: primitives}
    - {model: anymal_c, collision: feet_and_trunk}
  fmus.ctrl.parameters.mode: [0, 1, 2]
