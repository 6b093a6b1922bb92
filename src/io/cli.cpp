#include "flock_slam/io/cli.h"

#include <iostream>
#include <limits>
#include <type_traits>

namespace flock_slam::io {

CommandLine::CommandLine(int argc, char** argv, const std::set<std::string>& options,
                         const std::set<std::string>& flags) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      help_ = true;
      continue;
    }
    if (arg.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + arg + "'");
    std::string name = arg.substr(2);
    std::string value;
    const std::size_t eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (flags.count(name) && !inline_value) {
      flags_.insert(name);
    } else if (options.count(name)) {
      if (!inline_value) {
        if (i + 1 >= argc) throw UsageError("option --" + name + " needs a value");
        value = argv[++i];
      }
      values_[name] = value;
    } else {
      throw UsageError("unknown option --" + name);
    }
  }
}

std::string CommandLine::get(const std::string& name, const std::string& fallback) const {
  const auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

std::string CommandLine::required(const std::string& name) const {
  const auto it = values_.find(name);
  if (it == values_.end() || it->second.empty()) throw UsageError("missing required option --" + name);
  return it->second;
}

double CommandLine::get_double(const std::string& name, double fallback) const {
  if (!has(name)) return fallback;
  try {
    std::size_t used = 0;
    const double value = std::stod(get(name, ""), &used);
    if (used != get(name, "").size()) throw std::invalid_argument("trailing characters");
    return value;
  } catch (const std::exception&) {
    throw UsageError("option --" + name + " expects a number, got '" + get(name, "") + "'");
  }
}

long long CommandLine::get_int(const std::string& name, long long fallback) const {
  if (!has(name)) return fallback;
  try {
    std::size_t used = 0;
    const long long value = std::stoll(get(name, ""), &used);
    if (used != get(name, "").size()) throw std::invalid_argument("trailing characters");
    return value;
  } catch (const std::exception&) {
    throw UsageError("option --" + name + " expects an integer, got '" + get(name, "") + "'");
  }
}

namespace {

template <typename T>
std::string range_text(T lo, T hi) {
  const auto text = [](T v) {
    std::string s = std::to_string(v);
    if constexpr (std::is_floating_point_v<T>) {
      s.erase(s.find_last_not_of('0') + 1);
      if (!s.empty() && s.back() == '.') s.pop_back();
    }
    return s;
  };
  if (hi == std::numeric_limits<T>::max()) return "at least " + text(lo);
  return "between " + text(lo) + " and " + text(hi);
}

}  // namespace

double CommandLine::get_double(const std::string& name, double fallback, double lo, double hi) const {
  const double value = get_double(name, fallback);
  if (has(name) && !(value >= lo && value <= hi)) {
    throw UsageError("option --" + name + " expects a number " + range_text(lo, hi) + ", got '" + get(name, "") + "'");
  }
  return value;
}

long long CommandLine::get_int(const std::string& name, long long fallback, long long lo, long long hi) const {
  const long long value = get_int(name, fallback);
  if (has(name) && (value < lo || value > hi)) {
    throw UsageError("option --" + name + " expects an integer " + range_text(lo, hi) + ", got '" + get(name, "") + "'");
  }
  return value;
}

int run_tool(const std::string& name, const std::string& usage, const std::function<int()>& body) {
  try {
    return body();
  } catch (const UsageError& error) {
    std::cerr << name << ": " << error.what() << "\n" << usage;
    return 2;
  } catch (const std::exception& error) {
    std::cerr << name << ": error: " << error.what() << "\n";
    return 1;
  }
}

}  // namespace flock_slam::io
