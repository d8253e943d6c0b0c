# The static table under one hard, low light from the side (a single lamp beside
# the cell, or the sun through a skylight): every fruit's far side is in its own
# shadow (only the ambient share reaches it) and each fruit casts a long shadow
# on the belt, away from the light. Otherwise the static table, fruit for fruit.
name: hard_light
seed: 1
belt:
  # The belt plane z = height_m in the robot base frame, running along +x under the
  # controller's look pose [0.0, -0.40, 0.45, π, 0, 0].
  height_m: 0.0
  centre_xy_m: [0.0, -0.40]
  direction: [1.0, 0.0]
  speed_m_s: 0.0
  width_m: 0.4
  start_m: -0.18
  end_m: 0.18
  colour_bgr: [60, 135, 50]
fruit:
  count: 8
  squash_max: 0.08
  lateral_spread_m: 0.11
  touching_probability: 0.0
  types:                            # diameter of the widest horizontal axis; BGR colour
    apple:  {diameter_range_mm: [65, 85], colour_bgr: [40, 45, 185], weight: 1.0}
    orange: {diameter_range_mm: [65, 80], colour_bgr: [20, 125, 240], weight: 1.0}
    lemon:  {diameter_range_mm: [55, 70], colour_bgr: [40, 210, 235], weight: 0.7}
    lime:   {diameter_range_mm: [45, 60], colour_bgr: [40, 185, 120], weight: 0.5}
    peach:  {diameter_range_mm: [60, 75], colour_bgr: [90, 150, 235], weight: 0.7}
lighting:
  # gain = base · (1 + amplitude · sin(2π t / period)); base_gain plays the camera's
  # exposure: the belt, lit at 30°, gets 0.08 + 0.92·sin 30° = 0.54 of the light,
  # so 1.6 keeps it near the diffuse tables' brightness (0.86 of it) while a fruit's
  # face turned to the lamp is up to 1.6× brighter than under diffuse light.
  base_gain: 1.6
  variation_amplitude: 0.0
  variation_period_s: 120
  hard_light:
    azimuth_deg: 150                # towards the lamp: across the belt, slightly upstream
    elevation_deg: 30               # low: the shadowed crescent is 25 % of a fruit's disc
    # What reaches the shadowed side and the cast shadows: a lamp in a dim hall. A
    # fruit's dark side is 0.16–0.29 of the lit belt's brightness (apple … lemon),
    # below the darkness floor a detector keeps for stains (0.25 in config/sim.yaml).
    ambient: 0.08
distractors:
  leaves: 4
  stains: 6
camera_file: cameras/sim_eye_in_hand.yaml   # the true camera the simulation renders with (shared by every scene)
checkerboard:
  enabled: false
bin:                                # drop-off bin beside the belt, within the UR5e's reach
  centre_m: [0.30, 0.05, 0.10]
  size_m: [0.30, 0.20]
