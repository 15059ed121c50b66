if(TARGET handfit_silhouette AND TARGET handfit_scenes AND TARGET handfit_vision)
  handfit_add_test(NAME silhouette/silhouette_test SRCS silhouette_test.cc
    LIBS handfit::silhouette handfit::scenes handfit::vision)
endif()
