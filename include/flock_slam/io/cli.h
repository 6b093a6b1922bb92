// A small command-line parser shared by the flock_* tools: "--name value"
// options and "--flag" switches, with a usage text, unknown-option errors and
// typed getters that name the option when a value does not parse.
#pragma once

#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace flock_slam::io {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class CommandLine {
 public:
  // `options` take a value, `flags` do not. Throws UsageError on an unknown
  // option, a missing value or a stray positional argument. "--help" sets
  // help().
  CommandLine(int argc, char** argv, const std::set<std::string>& options,
              const std::set<std::string>& flags = {});

  bool help() const { return help_; }
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  bool flag(const std::string& name) const { return flags_.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback) const;
  std::string required(const std::string& name) const;
  double get_double(const std::string& name, double fallback) const;
  long long get_int(const std::string& name, long long fallback) const;
  // The same, and a UsageError naming the option, the value and the range
  // when the value lies outside [lo, hi].
  double get_double(const std::string& name, double fallback, double lo, double hi) const;
  long long get_int(const std::string& name, long long fallback, long long lo, long long hi) const;

 private:
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_;
  bool help_ = false;
};

// A tool's main: runs `body` and turns what it throws into the exit status
// every flock tool uses - a UsageError: "NAME: why" and the usage, 2; any
// other error: "NAME: error: why", 1.
int run_tool(const std::string& name, const std::string& usage, const std::function<int()>& body);

}  // namespace flock_slam::io
