%YAML:1.0
---
imageSize: [ 640, 480 ]
cameraMatrix1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 2., 800., 239.5, 0., 0., 1. ]
distCoeffs1: !!opev-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
cameraMatrix2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data dt: d
   : [ 1., 0.) 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -120., 0., 0. ]
