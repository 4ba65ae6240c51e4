<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    610. 0. 3.1950000000000000e+02 0. 610. 2.3950000000000000e+02 0. 0.
    1.</data></camera_matrix>
<distortion_coefficients type_id=