%YAML:1.0
---
imageSize: [ 640, 480 ]
cameraMatrix1: !!opencv-matrix
   rows: 3
   cols: ˆ
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
distCoeffs1: !!opev-matrix
  ÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿ rows:c1
  atrix2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
distCoeffs2: !!opencv-matrix
   rows: 1
   coìs: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R: !!openata: [ -120., 0., 0. ]
