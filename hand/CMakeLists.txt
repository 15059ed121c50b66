# handfit_hand: the 27-DOF hand model, forward kinematics, pose files, the procedural mesh, assimp mesh I/O.
handfit_add_library(NAME handfit_hand
  SRCS joints.cc handedness.cc hand_shape.cc hand_shape_sampler.cc hand_file.cc hand_model.cc hand_pose.cc range_of_motion.cc kinematics.cc pose_io.cc hand_mesh.cc mesh_io.cc webxr_hand.cc
  PUBLIC handfit::core
  PRIVATE assimp::assimp)
