#include "srpose/core/config.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace srpose {

bool ParseWxH(const std::string& text, int* w, int* h) {
  char x = 0, extra = 0;
  return std::sscanf(text.c_str(), "%d%c%d%c", w, &x, h, &extra) == 3 && x == 'x';
}
namespace {

namespace fs = std::filesystem;

std::string Join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

std::string Describe(const YAML::Node& node) {
  if (!node || node.IsNull()) return "(empty)";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  YAML::Emitter out;
  out << YAML::Flow << node;
  return out.c_str();
}

// The key of a map entry; YAML allows lists or maps as keys, configs do not.
std::string KeyOf(const YAML::Node& key, const std::string& where) {
  SRPOSE_CHECK(key.IsScalar(), "config ", where, ": keys must be plain names, got ", Describe(key));
  return key.Scalar();
}

// Records the origin of every leaf under `node`.
void RecordOrigins(const YAML::Node& node, const std::string& prefix, const std::string& file,
                   std::map<std::string, std::string>* origin) {
  if (node.IsMap()) {
    for (const auto& item : node) {
      RecordOrigins(item.second, Join(prefix, KeyOf(item.first, file)), file, origin);
    }
  } else {
    (*origin)[prefix] = file;
  }
}

// Deep-merges `over` into `base` (maps merge key by key, anything else replaces).
void Merge(YAML::Node base, const YAML::Node& over) {
  for (const auto& item : over) {
    const std::string key = KeyOf(item.first, "merge");
    YAML::Node existing = base[key];
    if (existing.IsMap() && item.second.IsMap()) {
      Merge(existing, item.second);
    } else {
      base[key] = YAML::Clone(item.second);
    }
  }
}

YAML::Node ParseYaml(const std::string& text, const std::string& name) {
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    SRPOSE_FAIL("config ", name, ": invalid YAML at line ", e.mark.line + 1, ", column ",
                e.mark.column + 1, ": ", e.msg);
  }
  if (node.IsNull()) return YAML::Node(YAML::NodeType::Map);
  SRPOSE_CHECK(node.IsMap(), "config ", name, ": the top level must be a map of sections");
  return node;
}

std::vector<std::string> BaseList(const YAML::Node& base, const std::string& file) {
  if (base.IsScalar()) return {base.Scalar()};
  SRPOSE_CHECK(base.IsSequence(), "config ", file, ": 'base' must be a file name or a list");
  std::vector<std::string> out;
  for (const auto& item : base) {
    SRPOSE_CHECK(item.IsScalar(), "config ", file, ": 'base' entries must be file names");
    out.push_back(item.Scalar());
  }
  return out;
}

void LoadInto(const std::string& path, std::vector<std::string>* chain, ConfigSource* out) {
  const std::string canonical = fs::weakly_canonical(path).string();
  for (const auto& seen : *chain) {
    SRPOSE_CHECK(seen != canonical, "config ", path, ": 'base' cycle (", path,
                 " is already being loaded)");
  }
  std::error_code ec;
  // A folder or a device (e.g. a base: /dev/zero) would never yield a config.
  SRPOSE_CHECK(!fs::exists(path, ec) || fs::is_regular_file(path, ec), "config ", path,
               ": not a regular file");
  std::ifstream in(path);
  SRPOSE_CHECK(in.good(), "config ", path, ": cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  YAML::Node node = ParseYaml(text.str(), path);
  chain->push_back(canonical);
  if (node["base"]) {
    for (const auto& base : BaseList(node["base"], path)) {
      const fs::path base_path = fs::path(path).parent_path() / base;
      LoadInto(base_path.string(), chain, out);
    }
    node.remove("base");
  }
  chain->pop_back();
  RecordOrigins(node, "", path, &out->origin);  // first: it names the file of a bad key
  Merge(out->root, node);
}

std::vector<std::string> SplitKey(const std::string& key) {
  std::vector<std::string> parts;
  std::stringstream in(key);
  std::string part;
  while (std::getline(in, part, '.')) parts.push_back(part);
  return parts;
}

}  // namespace

std::string ConfigSource::OriginOf(const std::string& key) const {
  auto it = origin.find(key);
  return it == origin.end() ? std::string("defaults") : it->second;
}

ConfigSource LoadConfigFile(const std::string& path) {
  ConfigSource source;
  std::vector<std::string> chain;
  LoadInto(path, &chain, &source);
  return source;
}

ConfigSource LoadConfigText(const std::string& text, const std::string& name) {
  ConfigSource source;
  YAML::Node node = ParseYaml(text, name);
  RecordOrigins(node, "", name, &source.origin);
  Merge(source.root, node);
  return source;
}

void ApplyOverrides(ConfigSource* source, const std::vector<std::string>& overrides) {
  for (const auto& item : overrides) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw UsageError("--set " + item + ": expected key=value, e.g. --set model.n_layers=2");
    }
    const std::string key = item.substr(0, eq);
    const std::vector<std::string> parts = SplitKey(key);
    YAML::Node value;
    try {
      value = YAML::Load(item.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw UsageError("--set " + item + ": cannot parse the value: " + e.msg);
    }
    std::vector<YAML::Node> path{source->root};
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node next = path.back()[parts[i]];
      if (!next.IsMap()) {
        SRPOSE_CHECK(!next.IsDefined() || next.IsNull(), "--set ", item, ": '", parts[i],
                     "' is not a section");
        path.back()[parts[i]] = YAML::Node(YAML::NodeType::Map);
        next = path.back()[parts[i]];
      }
      path.push_back(next);
    }
    path.back()[parts.back()] = value;
    source->origin[key] = "--set " + item;
  }
}

ConfigReader::ConfigReader(const YAML::Node& node, std::string prefix, const ConfigSource* source)
    : node_(node), prefix_(std::move(prefix)), source_(source) {}

YAML::Node ConfigReader::Child(const char* key) const {
  const YAML::Node& node = node_;
  return node[key];
}

std::string ConfigReader::Path(const std::string& key) const { return Join(prefix_, key); }

void ConfigReader::Fail(const std::string& key, const YAML::Node& value,
                        const std::string& why) const {
  const std::string path = Path(key);
  const std::string origin = source_ ? source_->OriginOf(path) : std::string("config");
  throw ConfigError(path, internal::Concat(why, " (got ", Describe(value), ", from ", origin, ")"));
}

void ConfigReader::RefuseUnknown() const {
  for (const auto& item : node_) {
    const std::string key = KeyOf(item.first, prefix_.empty() ? "top level" : prefix_);
    if (seen_.count(key)) continue;
    std::string known;
    for (const auto& k : seen_) known += (known.empty() ? "" : ", ") + k;
    Fail(key, item.second, "unknown config key; known keys here: " + known);
  }
}

void ConfigReader::Choice(const char* key, std::string& value,
                          const std::vector<std::string>& choices, const char* help) {
  Field(key, value, help);
  for (const auto& choice : choices) {
    if (choice == value) return;
  }
  std::string list;
  for (const auto& choice : choices) list += (list.empty() ? "" : " | ") + choice;
  const YAML::Node child = Child(key);
  Fail(key, child ? child : YAML::Node(value), "must be one of " + list);
}

namespace {
template <class T>
bool ScalarAs(const YAML::Node& node, T* out) {
  if (!node.IsScalar()) return false;
  try {
    *out = node.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}
}  // namespace

void ConfigReader::Parse(const YAML::Node& node, const char* key, bool* out) const {
  if (!ScalarAs(node, out)) Fail(key, node, "must be true or false");
}
void ConfigReader::Parse(const YAML::Node& node, const char* key, int* out) const {
  if (!ScalarAs(node, out)) Fail(key, node, "must be an integer");
}
void ConfigReader::Parse(const YAML::Node& node, const char* key, int64_t* out) const {
  if (!ScalarAs(node, out)) Fail(key, node, "must be an integer");
}
void ConfigReader::Parse(const YAML::Node& node, const char* key, double* out) const {
  if (!ScalarAs(node, out) || !std::isfinite(*out)) Fail(key, node, "must be a finite number");
}
void ConfigReader::Parse(const YAML::Node& node, const char* key, std::string* out) const {
  if (node.IsNull()) {
    *out = "";
    return;
  }
  if (!node.IsScalar()) Fail(key, node, "must be a string");
  *out = node.Scalar();
}
void ConfigReader::Parse(const YAML::Node& node, const char* key, std::vector<double>* out) const {
  if (!node.IsSequence()) Fail(key, node, "must be a list of numbers");
  out->clear();
  for (const auto& item : node) {
    double v = 0.0;
    if (!ScalarAs(item, &v) || !std::isfinite(v)) Fail(key, node, "must be a list of numbers");
    out->push_back(v);
  }
}
void ConfigReader::Parse(const YAML::Node& node, const char* key,
                         std::vector<std::string>* out) const {
  if (!node.IsSequence()) Fail(key, node, "must be a list of strings");
  out->clear();
  for (const auto& item : node) {
    if (!item.IsScalar()) Fail(key, node, "must be a list of strings");
    out->push_back(item.Scalar());
  }
}

void ConfigWriter::Field(const char* key, const std::vector<double>& value, const char*) {
  *out_ << YAML::Key << key << YAML::Value << YAML::Flow << value;
}
void ConfigWriter::Field(const char* key, const std::vector<std::string>& value, const char*) {
  *out_ << YAML::Key << key << YAML::Value << YAML::Flow << value;
}

void CheckWithContext(const std::string& prefix, const ConfigSource* source,
                      const std::function<void()>& check) {
  try {
    check();
  } catch (const ConfigError& e) {
    const std::string path = Join(prefix, e.key());
    const std::string origin = source ? source->OriginOf(path) : std::string("config");
    throw ConfigError(path, e.reason() + " [from " + origin + "]");
  }
}

}  // namespace srpose
