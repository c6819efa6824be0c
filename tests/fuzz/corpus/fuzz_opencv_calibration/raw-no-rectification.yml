%YAML:1.0
---
# Middlebury 2014 Adirondack (quarter resolution) written as an OpenCV stereo calibration.
# R1 R2 P1 P2 Q left out and image_size instead of image_width/image_height: the loader rectifies.
image_size: [ 718, 496 ]
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1038.018, 0.0, 322.037, 0.0, 1038.018, 243.393, 0.0, 0.0, 1.0 ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.0, 0.0, 0.0, 0.0, 0.0 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1038.018, 0.0, 375.308, 0.0, 1038.018, 243.393, 0.0, 0.0, 1.0 ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.0, 0.0, 0.0, 0.0, 0.0 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
