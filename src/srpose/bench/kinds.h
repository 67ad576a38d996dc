// The kinds `srpose bench --what K` times (docs/PERFORMANCE.md). Each declares the flags
// it reads beside the shared ones (keypoints, layers, batch, runs, warmup, precision) and
// fills one JSON object; the CLI's flag list, its help and its refusals follow from the
// declarations.
#pragma once

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "srpose/bench/timing.h"
#include "srpose/datasets/options.h"
#include "srpose/features/options.h"
#include "srpose/model/options.h"
#include "srpose/train/options.h"

namespace srpose::bench {

// A flag of one kind or a few: its name (without the dashes) and help line.
struct KindFlag {
  std::string name, help;
};

// The kind flags given on the command line, as text; GetInt refuses a bad value naming it.
class KindValues {
 public:
  KindValues() = default;
  explicit KindValues(std::map<std::string, std::string> values) : values_(std::move(values)) {}
  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::string Get(const std::string& name, const std::string& fallback = "") const;
  int GetInt(const std::string& name, int fallback) const;

 private:
  std::map<std::string, std::string> values_;
};

// What a kind runs on: the config's sections, the resolved timing and sizes, its flags and
// the JSON object it fills.
struct BenchContext {
  ModelOptions model;
  DetectorOptions detector;
  DataOptions data;
  TrainerOptions trainer;
  TimingOptions timing;
  bool precision_given = false;  // --precision was given: a detector runs at it too
  int64_t keypoints = 0, batch = 0;
  KindValues values;
  nlohmann::json* json = nullptr;
};

struct BenchKind {
  std::string name;
  std::function<BenchResult(BenchContext&)> run;
  std::vector<KindFlag> flags;  // read by this kind (beside the shared flags)
  std::string detector;         // the detector it times, if it times one alone
  bool fp32_only = false;       // refuses --precision
  bool sized = true;            // times --keypoints per view (the JSON's "keypoints")
};

// The fixed kinds, with one kind per registered detector after train-step.
const std::vector<BenchKind>& Kinds();
std::string KindNames();
// The kinds that read the kind flag `flag`, in table order.
std::vector<std::string> KindsReading(const std::string& flag);
// Every kind flag once, in the order the kinds declare them.
std::vector<KindFlag> KindFlags();

// One `srpose bench` run as given: unset values take the kind's defaults.
struct BenchRequest {
  std::string what;
  std::optional<int> keypoints, layers, batch, runs, warmup;
  std::optional<std::string> precision;
  std::string device = "cpu";
  std::map<std::string, std::string> kind_flags;  // name -> value of the kinds' own flags
  ModelOptions model;
  DetectorOptions detector;
  DataOptions data;
  TrainerOptions trainer;
};

// Runs it: the object `srpose bench --json` prints (the kind's fields, the timing, the
// build and the CPU). Throws UsageError naming the flag for an unknown kind, a flag the
// kind does not read, or a value out of range.
nlohmann::json RunBench(const BenchRequest& request);

}  // namespace srpose::bench
