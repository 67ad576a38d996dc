#include "srpose/core/registry.h"

namespace srpose {

std::string NameList(const std::vector<std::string>& names, const char* last) {
  std::string list;
  for (size_t i = 0; i < names.size(); ++i) {
    list += (i == 0 ? "" : i + 1 == names.size() ? last : ", ") + names[i];
  }
  return list;
}

}  // namespace srpose
