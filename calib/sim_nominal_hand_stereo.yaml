%YAML:1.0
---
# softpick hand-to-stereo calibration. T_gripper_rect maps points of the rectified left camera to the gripper (flange) frame (p_gripper = T * p_rect), translation in metres.
# The simulated cell's rig, its design values as a drawing gives them (include/softpick/sim/stereo_rig.hpp,
# StereoRigSpec::on_cell): 0.25 m from the grasp point (gripper z = 0.12 m), looking along gripper +y swung 40 deg
# about gripper z towards the +x finger; image down = gripper +z; the left camera 30 mm from the rig's centre.
T_gripper_rect: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ -0.766044443119, 0., -0.642787609687, 0.183678235715, -0.642787609687, 0., 0.766044443119, -0.172227482489, 0., 1., 0., 0.12, 0., 0., 0., 1. ]
method: nominal
disagreement_mm: -1.
disagreement_deg: -1.
