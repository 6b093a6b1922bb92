// ~parameters read strictly, for every node: a value of the wrong type is
// an error naming the key, the value and the type expected (where
// ros::NodeHandle::param would quietly use the default), and so is a key
// under ~ that nobody reads (a typo). Throws std::runtime_error.
#pragma once

#include <ros/ros.h>

#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace flock_slam::ros_bridge {

class ParamReader {
 public:
  explicit ParamReader(const ros::NodeHandle& pnh) : pnh_(pnh) {}

  template <typename T>
  void param(const std::string& key, T* value) {
    known_.insert(key);
    if (!pnh_.hasParam(key)) return;
    if (pnh_.getParam(key, *value)) return;
    XmlRpc::XmlRpcValue raw;
    pnh_.getParam(key, raw);
    std::string text = raw.getType() == XmlRpc::XmlRpcValue::TypeString ? "'" + static_cast<std::string>(raw) + "'"
                                                                         : raw.toXml();
    if (raw.getType() == XmlRpc::XmlRpcValue::TypeInt) text = std::to_string(static_cast<int>(raw));
    if (raw.getType() == XmlRpc::XmlRpcValue::TypeDouble) text = std::to_string(static_cast<double>(raw));
    if (raw.getType() == XmlRpc::XmlRpcValue::TypeBoolean) text = static_cast<bool>(raw) ? "true" : "false";
    throw std::runtime_error("~" + key + " is " + text + ", expected " + type_name(value));
  }
  // Keys read elsewhere (the flock's), first path component only.
  void also(const std::set<std::string>& keys) { known_.insert(keys.begin(), keys.end()); }
  void refuse_unknown() const {
    std::vector<std::string> names;
    if (!ros::param::getParamNames(names)) return;
    const std::string ns = pnh_.getNamespace() + "/";
    std::set<std::string> unknown;
    for (const std::string& name : names) {
      if (name.compare(0, ns.size(), ns) != 0) continue;
      const std::string key = name.substr(ns.size(), name.find('/', ns.size()) - ns.size());
      if (!known_.count(key)) unknown.insert(key);
    }
    if (unknown.empty()) return;
    std::string list, valid;
    for (const std::string& k : unknown) list += (list.empty() ? "~" : ", ~") + k;
    for (const std::string& k : known_) valid += (valid.empty() ? "" : ", ") + k;
    throw std::runtime_error("unknown parameter " + list + " (valid: " + valid + ")");
  }

 private:
  static const char* type_name(const std::string*) { return "a string"; }
  static const char* type_name(const double*) { return "a number"; }
  static const char* type_name(const int*) { return "a whole number"; }
  static const char* type_name(const bool*) { return "true or false"; }
  static const char* type_name(const std::vector<std::string>*) { return "a list of strings"; }
  static const char* type_name(const std::vector<int>*) { return "a list of whole numbers"; }

  const ros::NodeHandle& pnh_;
  std::set<std::string> known_;
};


}  // namespace flock_slam::ros_bridge
