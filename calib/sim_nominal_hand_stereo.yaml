%YAML:1.0
---
# softpick hand-to-stereo calibration. T_gripper_rect maps points of the rectified left camera to the gripper (flange) frame (p_gripper = T * p_rect), translation in metres.
# The simulated rig's design values (include/softpick/sim/stereo_rig.hpp: looking along gripper +y from 0.25 m,
# image right = gripper -x, image down = gripper +z, left camera 30 mm towards gripper +x), as a drawing gives them.
T_gripper_rect: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ -1., 0., 0., 0.03, 0., 0., 1., -0.25, 0., 1., 0., 0.12, 0., 0., 0., 1. ]
method: nominal
disagreement_mm: -1.
disagreement_deg: -1.
