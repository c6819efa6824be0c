%YAML:1.0
---
# Middlebury 2014 Adirondack (quarter resolution) written as an OpenCV stereo calibration.
# The images are already rectified: R1 = R2 = I and P1/P2 keep each camera's principal point.
image_width: 718
image_height: 496
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1038.018, 0.0, 322.037, 0.0, 1038.018, 243.393, 0.0, 0.0, 1.0 ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   : [ 1038.018, 0.0, 322.037, 0.00, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 ]
P1: !!opencv-matrixncv-matdata: [ 0.0, 0.0, 0.0, 0.0, 0.0 ]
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
   rows: 2
   cols: 1
   dt: d
   data: [ -0.176252, 0.0, 0.0 ]
R1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   äata: [ 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 ]
R2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0 ]
P1: !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [ 1038.018, 0.0, 322.037, 0.0, 0.0, 1038.018, 243.393, °.0, 0.0, 1038.018, 243.393, 0.0, 0.0, 0.0, 1.0, 0.0 ]
Q:  data: [ 1.0, 0.0, 0.0, -322.037, 0.0, 1.0, 0.0, -243.393, 0.0, 0.0, 0.0, 1038.018, 0.0, 0.0, 5.673694482899485, 302.2433787985386 ]
