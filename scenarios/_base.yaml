# Shared by every shipped scenario: the paper's gait (section V) and the run set-up. Tune controller parameters
# here (one source of truth); a scenario file only states what differs.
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
      stride: 0.10       # l_f (m)
      foot_height: 0.08  # h_f (m)
      period: 1.0        # T (s)
      radius: 1.5        # r (m)
      turn_dir: 1        # +1 left
      # Tuned in DART (issue 6) by a 40-draw random search on the paper terrain (both directions), checked on
      # flat_turn and straight_trot; the same in all three paper modes so the variants stay comparable. These equal
      # the FMU defaults (tests/test_tuning.py checks it).
      foot_x: -0.0364    # c1 of eq. (1): support under the CoM (the knees-back legs put it behind the hips)
      foot_x_slope: 0.164  # c1 moves forward by this per metre of stride beyond 0.1 m (issue 13, seeds 2000-2009)
      kp: [300.0, 300.0, 300.0]   # joint PD (abd, hip, knee), N.m/rad
      kd: [6.0, 6.0, 6.0]         # N.m.s/rad
      imp_M: 1.0         # M of eq. (11), kg
      imp_K: 11065.1     # K of eq. (11), N/m
      imp_vsz: 72053.8   # v_sz of eq. (13), N/(m.rad)
      geo_gain: 3.3524   # gain on O_i (eq. 12, Fig. 14)
      pitch_gain: 0.5511  # pitch leg-height term, added to the paper (see README)
      reflex_lift: 0.04   # m, stumble reflex, added to the paper (see README); frees a foot pinned on a box face
      reflex_force: 20.0  # N, contact force on a foot in its early swing that marks an obstruction
      comp_enable: 1     # stepwise turning-error compensation (Figs. 15-16); its values below were tuned in
      # issue 13 on radii 0.6-6.5 m, terrain seeds 1000-1002 and paper_proposed, not the envelope's evaluation set
      comp_threshold: 0.3  # 1/m, bound of the stage-1 curvature correction (Fig. 15)
      comp_gain: 0.3     # poles of the circle following per step period (g = comp_gain / (2 l_f))
      comp_updates: 2    # loop updates per step period: at its end and at the pair switch (once per step)
      shift_gain: 0.02   # m^2, stage-2 lateral shift per 1/m of correction beyond the stage-1 bound
      shift_max: 0.03    # m, lateral shift bound (leg workspace)
outputs:
  interval: 0.01
