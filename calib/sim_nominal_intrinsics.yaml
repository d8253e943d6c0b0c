%YAML:1.0
---
# softpick camera intrinsics. Pixels as OpenCV: (0,0) is the centre of the top-left pixel; distortion k1 k2 p1 p2 k3; rms_px < 0 means unknown.
camera_name: sim_eye_in_hand
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 610., 0., 320., 0., 610., 240., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -1.2000000000000000e-01, 5.0000000000000003e-02, 0., 0., 0. ]
rms_px: -1.
per_view_errors: []
dropped_views:
   []
