image_width: 640
image_height: 480
camera_name: left
camera_matrix:
  rows: 3
  cols: 3
  data:
  - 513.7708280463784
  - 0.0
  - 319.34676549784666
  - 0.0
  - 513.9861738455091
  - 239.36016696872758
  - 0.0
  - 0.0
  - 1.0
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - 0.000757013424973919
  - -0.006871491536746121
  - 2.4773548352224486e-05
  - 0.00010317031562644432
  - 0.0
rectification_matrix:
  rows: 3
  cols: 3
  data:
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
projection_matrix:
  rows: 3
  cols: 4
  data:
  - 513.7708280463784
  - 0.0
  - 319.34676549784666
  - 0.0
  - 0.0
  - 513.9861738455091
  - 239.36016696872758
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
