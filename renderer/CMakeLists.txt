# handfit_renderer: headless OSMesa stereo rendering of the hand and its markers (RGB, depth, mask).
# OSMesa, OpenCV (lens-distortion remap, image loading) and GLM stay PRIVATE: the public API uses
# our types only (renderer/renderer.h).
handfit_add_library(NAME handfit_renderer
  SRCS gl_context.cc gl_core.cc msaa_edges.cc readback.cc renderer.cc shaders.cc sphere_impostors.cc
  PUBLIC handfit::hand
  PRIVATE PkgConfig::OSMESA glm::glm ${OpenCV_LIBS})
