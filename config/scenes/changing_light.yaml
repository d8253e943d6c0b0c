# The static table under a hard light that changes while the cell works: the lamp
# (or the sun past a skylight) swings round the cell and rises and sinks, so the
# shadows turn and stretch, and the exposure drifts (dimmer and brighter).
name: changing_light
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
  # gain = base · (1 + amplitude · sin(2π t / period)): the light dims to 0.75 and
  # brightens to 1.25 every 7 s. base_gain plays the camera's exposure for the
  # belt at the light's mean elevation (0.10 + 0.90·sin 40° = 0.68 of the light).
  base_gain: 1.4
  variation_amplitude: 0.25
  variation_period_s: 7
  hard_light:
    # Both angles follow angle + sweep · sin(2π t / sweep_period_s): the light
    # swings from across the belt on one side (0°) to the other (180°) and back,
    # from 25° up to 55° and down, every 20 s.
    azimuth_deg: 90
    azimuth_sweep_deg: 90
    elevation_deg: 40
    elevation_sweep_deg: 15
    sweep_period_s: 20
    ambient: 0.10
distractors:
  leaves: 4
  stains: 6
camera_file: cameras/sim_eye_in_hand.yaml   # the true camera the simulation renders with (shared by every scene)
checkerboard:
  enabled: false
bin:                                # drop-off bin beside the belt, within the UR5e's reach
  centre_m: [0.30, 0.05, 0.10]
  size_m: [0.30, 0.20]
