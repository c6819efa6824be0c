%YAML:1.0
---
image_width: 10
image_height: 10
M1: !!opencv-matrix
   rows: 30000
   cols: 30000
   dt: d
   data: [ 1.0 ]
