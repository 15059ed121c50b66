handfit_add_library(NAME handfit_hand
  SRCS joints.cc hand_model.cc hand_pose.cc kinematics.cc pose_io.cc hand_mesh.cc
  PUBLIC handfit::core)
