image_width: 1288
image_height: 964
camera_name: optix
camera_matrix:
  rows: 3
  cols: 3
  data: [722.473, 0, 666.673, 0, 724.568, 439.09, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.385, 0.227, 0.0011, -0.000491, -0.0848]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [722.473, 0, 666.673, 0, 0, 724.568, 439.09, 0, 0, 0, 1, 0]
