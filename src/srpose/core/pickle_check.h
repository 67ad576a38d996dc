// A pre-flight check of torch.save / torch::pickle_save files before LibTorch reads them.
//
// LibTorch's unpickler trusts the length fields of the pickle: one damaged length makes it
// allocate (and clear) up to 4 GiB before it fails, which can end the process. This walks
// the zip archive (core/zip.h, CRC-checked) and the opcodes of its data.pkl, refusing an
// argument that runs past the end, an unknown opcode or a missing STOP.
#pragma once

#include <string>

namespace srpose {

// Throws srpose::Error with the reason (without the file name) when `bytes` is not a
// well-formed torch zip archive with a well-formed pickle.
void CheckTorchPickle(const std::string& bytes);

}  // namespace srpose
