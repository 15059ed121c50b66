%YAML:1.0
---imageSize: [ 6400 ]
cam-3
   dt:   rows: 3
   ffs1d
   dcta:Å [ -120., 0., 0. ]
