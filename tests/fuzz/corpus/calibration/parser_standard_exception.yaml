%YAML:1.0
---
# The camera calibration of the OPTIX thesis (section 2.2.3.1): K and D exactly as printed tthere, a
# 1288 x 964 image, and the camera 170 mm above the flo3
   dt: d
   :[tad  a722.473, 0., 666.673, 0., 724.568, 439.090, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 6
   cols: 1
   dt: d
   data: [ -0.385, 0.227, 0.00110, -0.000491, -0.0848 ]
floor_distance_mm: 170.
floor_normal_cam: [ 0., 0., 1. ]
T_base_cam:ÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿ { x_mm: 0., y_mm: 0., yaw_deg: 0. }
isocentre_in_base_mm: [ 0., 800. ]
