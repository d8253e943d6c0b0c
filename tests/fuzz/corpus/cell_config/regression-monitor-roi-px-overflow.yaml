arm: {link: sim}
valve: {kind: sim}
camera: {kind: sim, intrinsics_file: i.yaml, hand_eye_file: h.yaml}
back_projection: {belt_height_m: 0.0}
look_pose: [0, -0.3, 0.5, 3.14, 0, 0]
monitor: {roi_px: [1e10, 0, 10, 10]}
