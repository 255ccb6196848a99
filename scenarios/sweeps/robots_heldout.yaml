description: >-
  Held-out robots of the scaling rules (issue 28), never tuned on: hunter_half and longleg
  (quadturn.variants.HELDOUT, written by `python scripts/heldout_robots.py reports/robots`) x r in {1.5, 2.5, 5,
  10} body lengths L x both directions x the robot's default stride and 1.5x it x flat ground and random boxes up to
  4 % of its stance height (evaluation seeds 0 and 1, robots_envelope.yaml's field), the compensation on: 96 runs
  of 60 s of the proposed controller from the robots' scaled defaults alone (scenarios/robot_turn.yaml).
  Terrain-major, then robot: --limit 32 keeps flat ground for both robots. The table and the held-out goal check
  per robot: `bash scripts/robots_heldout.sh` (it writes the URDFs first).
# The URDFs are generated output (reports/ is not committed): robot.model is relative to the base scenario's
# folder (scenarios/) and needs: to this file's, both the repository's reports/robots/. Without them the sweep
# exits 2 naming the file and the generator to run (needs:).
scenario: ../robot_turn.yaml
set:
  duration: 60
  fmus.ctrl.parameters.mode: 2
  fmus.ctrl.parameters.comp_enable: 1
grid:
  relative.terrain:
    - {kind: flat}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 0}
    - {kind: random, max_height: 0.04, extent: 21, min_size: 0.17, max_size: 0.83, clear_radius: 1, density: 0.36, seed: 1}
  robot:
    - {model: ../reports/robots/hunter_half.urdf}
    - {model: ../reports/robots/longleg.urdf}
  relative.radius: [1.5, 2.5, 5, 10]
  fmus.ctrl.parameters.turn_dir: [1, -1]
  relative.stride: [1, 1.5]
needs:
  ../../reports/robots/hunter_half.urdf: python scripts/heldout_robots.py reports/robots
  ../../reports/robots/longleg.urdf: python scripts/heldout_robots.py reports/robots
