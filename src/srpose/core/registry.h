// A table of named entries (the detectors, the datasets) that the choice lists, checks, help
// texts and factories are generated from. The built-in entries come first; others are added
// with Add at static initialisation. The first read seals the table: adding later throws, so
// the table never changes while something uses it.
#pragma once

#include <atomic>
#include <string>
#include <utility>
#include <vector>

#include "srpose/core/config.h"
#include "srpose/core/error.h"

namespace srpose {

// "a, b or c" (`last` " and ": "a, b and c").
std::string NameList(const std::vector<std::string>& names, const char* last = " or ");

// Spec: any struct with a `std::string name`.
template <class Spec>
class Registry {
 public:
  // `what` names an entry in messages ("detector", "dataset").
  Registry(std::string what, std::vector<Spec> built_in)
      : what_(std::move(what)), specs_(std::move(built_in)) {}

  const std::vector<Spec>& All() const {
    sealed_.store(true, std::memory_order_relaxed);
    return specs_;
  }
  const Spec* Find(const std::string& name) const {
    for (const Spec& spec : All()) {
      if (spec.name == name) return &spec;
    }
    return nullptr;
  }
  // Throws ConfigError("name", ...) listing the known names.
  const Spec& Named(const std::string& name) const {
    const Spec* spec = Find(name);
    if (!spec) {
      throw ConfigError("name", "unknown " + what_ + " '" + name + "' (" + NameList(Names()) + ")");
    }
    return *spec;
  }
  std::vector<std::string> Names() const {
    std::vector<std::string> names;
    for (const Spec& spec : All()) names.push_back(spec.name);
    return names;
  }
  // Throws on a table already read, an empty name or a name taken.
  void Add(Spec spec) {
    SRPOSE_CHECK(!sealed_.load(std::memory_order_relaxed), "registering ", what_, " '", spec.name,
                 "': the table is already in use; register at static initialisation");
    SRPOSE_CHECK(!spec.name.empty(), "registering a ", what_, ": the entry has no name");
    for (const Spec& other : specs_) {
      SRPOSE_CHECK(other.name != spec.name, "registering ", what_, " '", spec.name,
                   "': the name is taken");
    }
    specs_.push_back(std::move(spec));
  }

 private:
  std::string what_;
  std::vector<Spec> specs_;
  mutable std::atomic<bool> sealed_{false};
};

}  // namespace srpose
