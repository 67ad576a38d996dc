#include "srpose/cli/args.h"

#include "srpose/core/error.h"
#include "srpose/core/flag_parse.h"

namespace srpose::cli {

Args& Args::Flag(const std::string& name, const std::string& help, bool is_switch) {
  specs_[name] = Spec{help, is_switch, false};
  order_.push_back(name);
  return *this;
}

Args& Args::Repeated(const std::string& name, const std::string& help) {
  specs_[name] = Spec{help, false, true};
  order_.push_back(name);
  return *this;
}

void Args::Parse(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") throw HelpRequested(Help());
    if (arg.rfind("--", 0) != 0) {
      positional_.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2), value;
    const bool inline_value = name.find('=') != std::string::npos;
    if (inline_value) {
      value = name.substr(name.find('=') + 1);
      name = name.substr(0, name.find('='));
    }
    auto it = specs_.find(name);
    if (it == specs_.end()) throw UsageError("unknown flag --" + name + "\n" + Help());
    if (it->second.is_switch) {
      value = inline_value ? value : "true";
    } else if (!inline_value) {
      if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
      value = argv[++i];
    }
    if (!it->second.repeated && values_.count(name)) {
      throw UsageError("--" + name + " given twice");
    }
    // --set takes several k=v after one flag: --set a=1 b=2
    values_[name].push_back(value);
    if (it->second.repeated) {
      while (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0 &&
             std::string(argv[i + 1]).find('=') != std::string::npos) {
        values_[name].push_back(argv[++i]);
      }
    }
  }
}

bool Args::Has(const std::string& name) const { return values_.count(name) > 0; }

std::string Args::Get(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second.back();
}

std::string Args::Require(const std::string& name) const {
  if (!Has(name)) throw UsageError("missing required flag --" + name + "\n" + Help());
  return Get(name);
}

int Args::GetInt(const std::string& name, int fallback) const {
  return Has(name) ? ParseFlagInt(name, Get(name)) : fallback;
}

std::vector<std::string> Args::All(const std::string& name) const {
  auto it = values_.find(name);
  return it == values_.end() ? std::vector<std::string>{} : it->second;
}

std::string Args::Help() const {
  std::string out = "flags:\n";
  for (const auto& name : order_) {
    const auto& spec = specs_.at(name);
    out += "  --" + name + (spec.is_switch ? "" : " VALUE") + "\t" + spec.help + "\n";
  }
  return out;
}

}  // namespace srpose::cli
