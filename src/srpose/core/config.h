// Strict YAML configs mapped onto options structs.
//
// Every options struct lists its fields once in a Visit method:
//
//   template <class V> void Visit(V& v) {
//     v.Field("n_layers", n_layers, "number of self + cross layers");
//     v.Choice("task", task, {"scene", "object"}, "scene or object task");
//   }
//
// and checks value ranges in Check(), which throws ConfigError naming the key. The same
// Visit drives reading (type-checked, unknown keys refused), writing (the resolved config)
// and listing the known keys. A config file may name `base: other.yaml` (relative to the
// file) to extend it; `--set a.b=value` overrides apply after all files are merged.
#pragma once

#include <yaml-cpp/yaml.h>

#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "srpose/core/error.h"

namespace srpose {

// A value that fails validation: `key` is the dotted path relative to the struct that threw.
class ConfigError : public Error {
 public:
  ConfigError(std::string key, const std::string& message)
      : Error(key + ": " + message), key_(std::move(key)), reason_(message) {}
  const std::string& key() const { return key_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string key_;
  std::string reason_;
};

// A merged YAML tree plus, for every leaf path, where its value came from.
struct ConfigSource {
  YAML::Node root = YAML::Node(YAML::NodeType::Map);
  std::map<std::string, std::string> origin;  // "model.n_layers" -> "configs/a.yaml"

  std::string OriginOf(const std::string& key) const;
};

// Reads `path` and the chain of `base:` files it extends (cycles refused).
// "WxH" (two integers joined by 'x', nothing after) into *w, *h; false if it is not that.
// Callers check the bounds.
bool ParseWxH(const std::string& text, int* w, int* h);

ConfigSource LoadConfigFile(const std::string& path);
// Parses YAML text (e.g. a config saved in a checkpoint); `name` is used in messages.
ConfigSource LoadConfigText(const std::string& text, const std::string& name);
// Applies "a.b=value" overrides; value is parsed as a YAML scalar or flow sequence.
void ApplyOverrides(ConfigSource* source, const std::vector<std::string>& overrides);

// Runs `check` and re-throws a ConfigError with the section prefix and the origin file.
void CheckWithContext(const std::string& prefix, const ConfigSource* source,
                      const std::function<void()>& check);

// Reads a YAML map into an options struct through its Visit, refusing unknown keys and
// wrong types; every message names the key path, its value and where it came from.
class ConfigReader {
 public:
  ConfigReader(const YAML::Node& node, std::string prefix, const ConfigSource* source);

  template <class T>
  void Field(const char* key, T& value, const char* help = "") {
    Mark(key);
    const YAML::Node child = Child(key);
    if (child) Parse(child, key, &value);
  }
  void Choice(const char* key, std::string& value, const std::vector<std::string>& choices,
              const char* help = "");
  // Sections are checked (S::Check) even when absent, so defaults are validated too.
  template <class S>
  void Section(const char* key, S& section, const char* help = "") {
    Mark(key);
    const YAML::Node child = Child(key);
    if (!child || child.IsNull()) {
      CheckWithContext(Path(key), source_, [&] { section.Check(); });
      return;
    }
    if (!child.IsMap()) Fail(key, child, "must be a map");
    ConfigReader sub(child, Path(key), source_);
    section.Visit(sub);
    sub.RefuseUnknown();
    CheckWithContext(Path(key), source_, [&] { section.Check(); });
  }
  void RefuseUnknown() const;

 private:
  YAML::Node Child(const char* key) const;
  void Mark(const char* key) { seen_.insert(key); }
  std::string Path(const std::string& key) const;
  [[noreturn]] void Fail(const std::string& key, const YAML::Node& value,
                         const std::string& why) const;
  void Parse(const YAML::Node& node, const char* key, bool* out) const;
  void Parse(const YAML::Node& node, const char* key, int* out) const;
  void Parse(const YAML::Node& node, const char* key, int64_t* out) const;
  void Parse(const YAML::Node& node, const char* key, double* out) const;
  void Parse(const YAML::Node& node, const char* key, std::string* out) const;
  void Parse(const YAML::Node& node, const char* key, std::vector<double>* out) const;
  void Parse(const YAML::Node& node, const char* key, std::vector<std::string>* out) const;

  YAML::Node node_;
  std::string prefix_;
  const ConfigSource* source_;
  std::set<std::string> seen_;
};

// Writes an options struct back to YAML (the resolved config of a run).
class ConfigWriter {
 public:
  explicit ConfigWriter(YAML::Emitter* out) : out_(out) {}
  template <class T>
  void Field(const char* key, const T& value, const char* help = "") {
    *out_ << YAML::Key << key << YAML::Value << value;
  }
  void Field(const char* key, const std::vector<double>& value, const char* help = "");
  void Field(const char* key, const std::vector<std::string>& value, const char* help = "");
  void Choice(const char* key, const std::string& value, const std::vector<std::string>&,
              const char* help = "") {
    Field(key, value);
  }
  template <class S>
  void Section(const char* key, S& section, const char* help = "") {
    *out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    section.Visit(*this);
    *out_ << YAML::EndMap;
  }

 private:
  YAML::Emitter* out_;
};

// Reads a whole config (top-level struct with Visit + Check) from a merged source.
template <class C>
C ReadConfig(const ConfigSource& source) {
  C config;
  ConfigReader reader(source.root, "", &source);
  config.Visit(reader);
  reader.RefuseUnknown();
  CheckWithContext("", &source, [&] { config.Check(); });
  return config;
}

template <class C>
std::string WriteConfig(const C& config) {
  C copy = config;  // Visit is shared with the reader, so it is not const
  YAML::Emitter out;
  out << YAML::BeginMap;
  ConfigWriter writer(&out);
  copy.Visit(writer);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

// One section `key` of a merged source into its options struct (read, refused unknown
// keys, checked): the keys the section sets over `base`'s values (the defaults, unless given).
template <class S>
S ReadConfigSection(const ConfigSource& source, const char* key, S base = S()) {
  ConfigReader reader(source.root, "", &source);
  reader.Section(key, base);
  return base;
}

// "key:\n  field: value\n..." for one options struct, readable by ReadConfigSection.
template <class S>
std::string WriteConfigSection(const char* key, const S& section) {
  S copy = section;
  YAML::Emitter out;
  out << YAML::BeginMap;
  ConfigWriter writer(&out);
  writer.Section(key, copy);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

// Throws ConfigError(key, ...) unless cond holds; the message shows the value.
template <class T>
void CheckKey(bool cond, const std::string& key, const T& value, const std::string& rule) {
  if (!cond) throw ConfigError(key, internal::Concat(rule, " (got ", value, ")"));
}

}  // namespace srpose
