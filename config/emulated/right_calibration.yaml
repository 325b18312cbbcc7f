image_width: 640
image_height: 480
camera_name: right
camera_matrix:
  rows: 3
  cols: 3
  data:
  - 515.3418312555362
  - 0.0
  - 319.1583634274276
  - 0.0
  - 515.4781655167066
  - 239.717561875381
  - 0.0
  - 0.0
  - 1.0
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - 0.0027194149825734318
  - -0.00461223475298034
  - -0.00020083191277907062
  - -0.00048191792582582594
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
  - 515.3418312555362
  - 0.0
  - 319.1583634274276
  - 0.0
  - 0.0
  - 515.4781655167066
  - 239.717561875381
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
