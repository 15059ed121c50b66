handfit_add_test(NAME hand/kinematics_test SRCS kinematics_test.cc LIBS handfit::hand)
handfit_add_test(NAME hand/hand_pose_test SRCS hand_pose_test.cc LIBS handfit::hand)
handfit_add_test(NAME hand/pose_io_test SRCS pose_io_test.cc LIBS handfit::hand)
