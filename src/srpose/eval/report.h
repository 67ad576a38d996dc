// Everything `srpose eval` writes into its output folder besides the qualitative pictures:
// results.jsonl, summary.json, summary.md, the precision-vs-threshold curves and the time
// breakdown chart, plus the map-free submission on request.
#pragma once

#include <string>
#include <vector>

#include "srpose/eval/results.h"
#include "srpose/eval/submission.h"

namespace srpose::eval {

// Fraction of pairs with value < threshold at each threshold (the curves' y values).
std::vector<double> PrecisionCurve(const std::vector<double>& values,
                                   const std::vector<double>& thresholds);

// precision_pose.png (pose error 0..30 deg), plus precision_add.png (ADD / ADD-S 0..10 cm)
// for objects and precision_vcre.png (0..200 px) for map-free; one series per method.
// Returns the paths written.
std::vector<std::string> WritePrecisionCurves(const std::string& dir,
                                              const std::vector<PairResult>& results,
                                              Benchmark benchmark);
// time_breakdown.png: mean ms per stage, one stacked bar per method.
std::string WriteTimeBreakdown(const std::string& dir, const std::vector<MethodSummary>& rows);

// results.jsonl, summary.json and summary.md; returns the summary rows.
std::vector<MethodSummary> WriteRunFiles(const std::string& dir, const RunInfo& info,
                                         const std::vector<PairResult>& results);

// The submission of one method's records: scene -> queries in record order.
Submission MakeSubmission(const std::vector<PairResult>& results, const std::string& method);

}  // namespace srpose::eval
