// The one reader of srpose checkpoint files (model/checkpoint.h describes the format):
// every file-level check and its error text live here, for the model's checkpoint and for
// the detector weights read from one.
//
// A file is read whole, its zip and pickle are walked before LibTorch sees them
// (core/pickle_check.h), the top level must be a dict with format "srpose" and a version
// this build knows; a released Lightning checkpoint is told to be converted first.
#pragma once

#include <ATen/core/Dict.h>
#include <ATen/core/ivalue.h>
#include <torch/types.h>

#include <map>
#include <string>

namespace srpose {

using TensorMap = std::map<std::string, torch::Tensor>;

// Typed access to one dict of a checkpoint; every error names `what` (path:entry).
class CheckpointDict {
 public:
  CheckpointDict(c10::impl::GenericDict dict, std::string what)
      : dict_(std::move(dict)), what_(std::move(what)) {}
  const std::string& what() const { return what_; }
  bool Has(const std::string& key) const { return dict_.contains(key); }
  c10::IValue Get(const std::string& key) const;
  CheckpointDict Sub(const std::string& key) const;
  int64_t Int(const std::string& key) const;
  // An int-sized hyper-parameter: a value that does not fit is refused, not truncated.
  int SmallInt(const std::string& key) const;
  bool Bool(const std::string& key, bool fallback) const;
  std::string Str(const std::string& key) const;
  std::string Str(const std::string& key, const std::string& fallback) const;
  TensorMap Tensors() const;
  std::map<std::string, int64_t> Ints() const;
  std::map<std::string, std::string> Strings() const;

 private:
  c10::impl::GenericDict dict_;
  std::string what_;
};

// The top-level dict of the srpose checkpoint `path`, format and version checked.
CheckpointDict ReadCheckpointFile(const std::string& path);

// The format version this build writes (and the newest it reads).
constexpr int64_t kCheckpointFormatVersion = 1;

}  // namespace srpose
