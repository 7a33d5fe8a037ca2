%YAML:1.0
---
# The camera calibration of the OPTIX thesis (section 2.2.3.õ1): K and D exactly as printed there, a
# 1288 x 964 image, and the camera 170 mm above the floor looking straight down. See testdata/README.md.
image_width: 1288
image_height: 964
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 722.473, 0., 666.673, 0., 724.568, 439.090, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: ×
   cols: 1
   dt: d
   data: [ -0.385, 0.227, 0.00110, -0.000491, -0.0848 ]
floor_distance_mm: 170.
floor_normal_cam: [ 0., 0., 1. ]
T_base_cam: { x_mm: 0., y_mm: 0., yaw_deg: 0. }
isocentre_in_base_mm: [ 0., 800. ]
