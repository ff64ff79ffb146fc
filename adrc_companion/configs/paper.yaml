# The parameters of Zhu et al., Drones 2022, 6, 350, and every open choice (docs/paper-notes.md).
# Frames: the paper's z-up world (x north, y west, z up) and FLU body; SI units, radians.

vehicle:                       # the TRUE quadrotor, flown by the plant (Section 4.4)
  mass: 1.65                   # kg
  gravity: 9.81                # m/s^2
  inertia: [0.1782, 0.1782, 0.03191]   # kg m^2
  rotor_inertia: 0.000099      # J_r, kg m^2 (Eq. 5)
  drag: [0.005567, 0.005567, 0.005567] # k_x, k_y, k_z N s/m; the paper gives two values, k_z = k_x (PAPER_NOTES 7)
  arm_length: 0.225            # m
  thrust_coefficient: 1.2e-5   # kappa, N s^2 (not in the paper: hover at ~585 rad/s per rotor)
  moment_coefficient: 2.0e-7   # c_N, N m s^2 (not in the paper: c_N / kappa = 0.0167 m)
  max_rotor_thrust: .inf       # N per rotor; the controller saturates (controllers.limits)
  motor_time_constant: 0.0     # s; 0 = no motor lag

disturbance:                   # Eqs. 65-66; each axis: offset + sum of a sin(w t + p) over [a, w, p]
  enabled: true
  position_units: acceleration # Eq. 9 adds d_x directly (PAPER_NOTES 8)
  attitude_units: acceleration # n_phi.. as rad/s^2 (the ESOs estimate accelerations; PAPER_NOTES 8)
  position:                    # Eq. 66, m/s^2
    x: {offset: 0.0, terms: [[0.2, 0.2, 0.0], [0.1, 0.3, 1.5707963267948966]]}
    y: {offset: 0.2, terms: [[0.4, 0.5, 1.5707963267948966]]}
    z: {offset: 0.1, terms: [[0.2, 0.1, 2.356194490192345]]}
  attitude:                    # Eq. 65
    x: {offset: 0.0, terms: [[0.3, 0.5, 1.0471975511965976]]}
    y: {offset: 0.1, terms: [[0.4, 0.5, 2.0943951023931953]]}
    z: {offset: 0.2, terms: [[0.3, 0.5, 2.356194490192345]]}

nominal:                       # what the controller believes (Section 4.4)
  mass: 1.65
  gravity: 9.81
  inertia: [0.1782, 0.1782, 0.03191]

differentiators:               # Eq. 22 (Section 4.1), Eqs. 60-61 (Section 4.2)
  istd: {R: 30, alpha: 8, beta: 10, gamma: 10, sigma: 0.9, attractor: sigmoid}
  han: {R: 30}
  sigmoid: {R: 30, mu0: 5, mu1: 5, mu2: 2, mu3: 2}

observers:                     # Table 1
  leso: {v1: 5, v2: 20, v3: 50}
  fteso: {k1: 5, k2: 20, k3: 50, a: 0.4}
  fxeso: {mu1: 5, mu2: 20, mu3: 50, alpha: 0.8, beta: 1.2, gamma: 2}
  # linear_zone: sig^a(e1) is linear for |e1| < 1e-4 (m or rad); without it the sig^0.2 term,
  # stepped at 1 ms, chatters at 5.8 Hz (docs/paper-notes.md, point 5). 0 = Eq. 29 exactly.
  vgfeso: {lambda1: 0.6, k: 50, epsilon: 0.1, L0: 50.0, L_min: 0.0, rule: inside, linear_zone: 1.0e-4}

controllers:                   # Table 3
  proposed:
    # Table 3 prints w = 5.5625 for both loops. In the position loop that value drives a
    # limit cycle of +-0.084 rad at 0.56 Hz in the attitude command; w = 0.5 and a boundary
    # layer |sigma| < 0.1 m/s (the law linear inside it) remove it (docs/paper-notes.md,
    # point 5; 0 = Eqs. 50-51 exactly). feedforward: the law derived from sigma-dot (true)
    # or Eq. 49 as printed (false).
    position: {c: 2, k: 2, w: 0.5, feedforward: true, boundary_layer: 0.1}
    attitude: {c: 2, k: 6, w: 5.5625, feedforward: true}
    # Not the paper: the position loop when the autopilot's attitude loop is the inner loop
    # (--output attitude|rates; apply: px4 = a PX4 that is not sitl-mock, always, never). On
    # PX4 1.15 SIH (about 0.2 s from attitude command to attitude): the gains above cycle at
    # 1.3 Hz through that lag; these leave 40 deg of phase margin; the position VGFESO linear
    # over 1 m and e' from its z2 (docs/tuning.md, "Real autopilots: the inner loop").
    behind_autopilot: {apply: px4, c: 0.8, k: 0.474, w: 0.075, boundary_layer: 0.1, linear_zone: 1.0, velocity_from: observer}
  adrc:
    omega0: 50
    position_kp: [10, 15, 15]  # k_x1, k_y1, k_z1
    position_kd: [2, 1.5, 5]   # k_x2, k_y2, k_z2
    attitude_kp: 900           # k_1
    attitude_kd: 60            # k_2
    td: han
  options:
    compensate_gravity: true   # PAPER_NOTES 6
    velocity_from: measured    # e' = x_d' - x' with the measured velocity (Eq. 48), or the ESO's z2
    td_start: reference        # PAPER_NOTES 12
  limits:
    thrust_min: 0.0
    thrust_max: 40.0           # N
    torque_max: [2.0, 2.0, 0.5]  # N m
    tilt_max: 0.6              # rad
    vz_min: 1.0                # m/s^2

experiments:
  seed: 1
  td:                          # Section 4.2 (PAPER_NOTES 9)
    amplitude: 1.0
    period: 10.0
    noise_variance: 0.01
    noise_rate: 1000.0
    duration: 20.0
    dt: 0.001
    R_values: [5, 10, 15, 20, 30, 50]
  eso:                         # Section 4.3 (PAPER_NOTES 10)
    duration: 20.0
    dt: 0.0001                 # the ESOs' fractional powers chatter at 1 ms (PAPER_NOTES 10)
    truth: prescribed
    settle_band: 0.0            # Table 2 settling: |error| <= settle_floor from then on (PAPER_NOTES 10)
    settle_floor: 0.05
  tracking:                    # Section 4.4 (PAPER_NOTES 11)
    duration: 20.0
    dt: 0.001
    start: on_reference
    yaw: 1.0471975511965976
    attitude_error_against: filtered
    position_error_against: raw
