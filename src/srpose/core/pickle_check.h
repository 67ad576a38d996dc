// A pre-flight check of torch.save / torch::pickle_save files before LibTorch reads them.
//
// Checkpoints come from third-party hosts, and LibTorch's unpickler trusts what the pickle
// says: a damaged length makes it allocate up to 4 GiB, a memo index sizes its memo table,
// a REDUCE calls whichever of its globals an integer on the stack names, a storage may
// claim more bytes than its record holds, and nesting is freed recursively. This walks the
// zip archive (core/zip.h, CRC-checked) and interprets data.pkl on an abstract stack first:
//  - globals: only torch._utils._rebuild_tensor_v2, torch.<Type>Storage,
//    collections.OrderedDict (a tensor's empty backward hooks) and
//    torch.jit._pickle.restore_type_tag (written by torch::pickle_save); anything else, and
//    any STACK_GLOBAL, INST, OBJ, NEWOBJ, BUILD or extension code, is refused (PickleRefused);
//  - REDUCE only calls one of those globals with the arguments it takes; tensors fit their
//    storage and storages their record;
//  - memo entries are numbered in order; containers nest at most kMaxPickleDepth deep (and
//    are never filled after being nested, so there are no cycles); the stack and the memo
//    hold at most kMaxPickleValues values; every length stays inside data.pkl.
#pragma once

#include <cstddef>
#include <string>
#include <utility>

#include "srpose/core/error.h"

namespace srpose {

constexpr size_t kMaxPickleDepth = 100;
constexpr size_t kMaxPickleValues = size_t{1} << 18;

// A global, call or object outside the allowlist; what() is one line without the file name,
// e.g. "refused pickle global posix.system". name() is the refused global ("" if none).
class PickleRefused : public Error {
 public:
  PickleRefused(const std::string& what, std::string name)
      : Error("refused pickle " + what), name_(std::move(name)) {}
  const std::string& name() const { return name_; }

 private:
  std::string name_;
};

// Lightning's own classes (lightning.*, lightning_fabric.*, pytorch_lightning.*): a released
// checkpoint to convert with scripts/convert_official_checkpoint.py.
bool IsLightningGlobal(const std::string& name);

// Throws PickleRefused as above, or srpose::Error with the reason (without the file name)
// when `bytes` is not a well-formed torch zip archive with a well-formed pickle.
void CheckTorchPickle(const std::string& bytes);

}  // namespace srpose
