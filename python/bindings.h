// The parts of the _srpose module beside the estimator (module.cc).
#pragma once

#include <pybind11/pybind11.h>

namespace srpose::python {

// srpose.Detector and srpose.detect.
void BindDetector(pybind11::module_& m);
// train, evaluate, export_features, load_config, build_info, threads, pictures.
void BindJobs(pybind11::module_& m);

}  // namespace srpose::python
