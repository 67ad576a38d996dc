// Detector flags shared by `srpose detect` and `srpose infer` (defined in detect.cc).
#pragma once

#include "srpose/cli/args.h"
#include "srpose/features/options.h"

namespace srpose::cli {

// --detector, --max-keypoints, --resize, --threshold.
void DeclareDetectorFlags(Args* args);
// The config's detector section with those flags (and --device) applied, checked; bad
// values are usage errors.
DetectorOptions DetectorFromFlags(const Args& args, DetectorOptions options);

}  // namespace srpose::cli
