// oneDNN's C API functions, found in the oneDNN the process already loaded (LibTorch's).
#pragma once

namespace srpose {

// The address of oneDNN's exported function `name`, or null where the loaded oneDNN does not
// export it (or none is loaded).
void* OneDnnSymbol(const char* name);

}  // namespace srpose
