#include "srpose/core/onednn.h"

#include <dlfcn.h>

namespace srpose {

void* OneDnnSymbol(const char* name) {
  if (void* fn = dlsym(RTLD_DEFAULT, name)) return fn;
  // A Python extension's libraries are not in the global scope: ask the loaded oneDNN.
  for (const char* library : {"libdnnl.so.3", "libdnnl.so.2"}) {
    if (void* lib = dlopen(library, RTLD_LAZY | RTLD_NOLOAD)) {
      if (void* fn = dlsym(lib, name)) return fn;
    }
  }
  return nullptr;
}

}  // namespace srpose
