// The compiled part of the Python package `handfit` (python/handfit/__init__.py re-exports it).
// docs/python.md describes the API.

#include <pybind11/pybind11.h>

#include "handfit_version.h"
#include "python/convert.h"

PYBIND11_MODULE(_handfit, m) {
  namespace py = pybind11;
  m.doc() = "handfit: the Lien & Huang (1998) hand fitter and its synthetic stereo harness, from numpy";
  m.attr("__version__") = HANDFIT_GIT_DESCRIBE;
  // Order matters only for argument and result types: the hand shape before the hand model, the
  // hand model before the fitter, the calibration before the renderer's results.
  handfit::python::RegisterShape(m);
  handfit::python::RegisterHand(m);
  handfit::python::RegisterFitter(m);
  handfit::python::RegisterTracker(m);
  handfit::python::RegisterVision(m);
  handfit::python::RegisterRender(m);
  handfit::python::RegisterDataset(m);
}
