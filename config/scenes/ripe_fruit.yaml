# Ripe fruit on the static table, with the air supply's regulator set for firm
# fruit (95 kPa): a grasp that holds the full supply bruises every one of them
# (ripe peaches survive 70–84 kPa, these apples up to 88 kPa; the gripper closes at
# 0.95 × supply). The stereo monitor's ease pulses are what spare them.
name: ripe_fruit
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
  count: 5
  squash_max: 0.08
  lateral_spread_m: 0.11
  touching_probability: 0.0
  types:                            # diameter of the widest horizontal axis; BGR colour
    peach:  {diameter_range_mm: [60, 70], colour_bgr: [90, 150, 235], weight: 1.0}
    apple:  {diameter_range_mm: [65, 72], colour_bgr: [40, 45, 185], weight: 0.6}
lighting:                           # gain = base · (1 + amplitude · sin(2π t / period))
  base_gain: 1.0
  variation_amplitude: 0.05
  variation_period_s: 120
distractors:
  leaves: 4
  stains: 6
camera_file: cameras/sim_eye_in_hand.yaml   # the true camera the simulation renders with (shared by every scene)
checkerboard:
  enabled: false
bin:                                # drop-off bin beside the belt, within the UR5e's reach
  centre_m: [0.30, 0.05, 0.10]
  size_m: [0.30, 0.20]
air_supply:
  pressure_kpa: 95
