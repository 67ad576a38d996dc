// Command-line flags of one subcommand: declared up front, unknown flags refused.
#pragma once

#include <exception>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace srpose::cli {

// Thrown by Parse on --help or -h: main prints the flag list on stdout and exits 0.
class HelpRequested : public std::exception {
 public:
  explicit HelpRequested(std::string help) : help_(std::move(help)) {}
  const char* what() const noexcept override { return help_.c_str(); }

 private:
  std::string help_;
};

class Args {
 public:
  // Declares --name taking a value (or a boolean switch when is_switch).
  Args& Flag(const std::string& name, const std::string& help, bool is_switch = false);
  // Declares a repeatable flag (e.g. --set), values kept in order.
  Args& Repeated(const std::string& name, const std::string& help);
  // Parses argv[first..]; throws UsageError on an unknown flag or a missing value and
  // HelpRequested on --help / -h.
  void Parse(int argc, char** argv, int first);

  bool Has(const std::string& name) const;
  std::string Get(const std::string& name, const std::string& fallback = "") const;
  std::string Require(const std::string& name) const;
  int GetInt(const std::string& name, int fallback) const;
  std::vector<std::string> All(const std::string& name) const;
  std::string Help() const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  struct Spec {
    std::string help;
    bool is_switch = false;
    bool repeated = false;
  };
  std::map<std::string, Spec> specs_;
  std::vector<std::string> order_;
  std::map<std::string, std::vector<std::string>> values_;
  std::vector<std::string> positional_;
};

}  // namespace srpose::cli
