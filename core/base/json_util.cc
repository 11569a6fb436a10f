#include "core/base/json_util.h"

#include <cmath>
#include <sstream>

namespace socnav::json_util {

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string Join(const std::string& path, size_t index) { return path + "[" + std::to_string(index) + "]"; }

const char* TypeName(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::object: return "an object";
    case Json::value_t::array: return "an array";
    case Json::value_t::string: return "a string";
    case Json::value_t::boolean: return "a boolean";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float: return "a number";
    default: return "an unsupported value";
  }
}

namespace {

Status CheckKeysIn(const Json& object, const std::string& path, const std::vector<const char*>& allowed) {
  if (!object.is_object()) {
    return Status::Error((path.empty() ? std::string("document") : path) + ": expected an object, got " +
                         TypeName(object));
  }
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool known = false;
    for (const char* a : allowed) known = known || it.key() == a;
    if (!known) {
      std::ostringstream os;
      os << Join(path, it.key()) << ": unknown key (allowed:";
      for (const char* a : allowed) os << ' ' << a;
      os << ')';
      return Status::Error(os.str());
    }
  }
  return Status::Ok();
}

}  // namespace

Status CheckKeys(const Json& object, const std::string& path, std::initializer_list<const char*> allowed) {
  return CheckKeysIn(object, path, std::vector<const char*>(allowed));
}

Status ReadNumberFields(const Json& object, const std::string& path, std::initializer_list<NumberField> fields) {
  if (object.is_null()) return Status::Ok();
  std::vector<const char*> keys;
  for (const NumberField& f : fields) keys.push_back(f.key);
  if (Status s = CheckKeysIn(object, path, keys); !s.ok()) return s;
  for (const NumberField& f : fields) {
    if (f.integer) {
      long v = *f.integer;
      if (Status s = ReadInt(object, f.key, path, static_cast<long>(f.lo), static_cast<long>(f.hi), &v, false); !s.ok())
        return s;
      *f.integer = static_cast<int>(v);
    } else if (Status s = ReadNumber(object, f.key, path, f.lo, f.hi, f.number, false); !s.ok()) {
      return s;
    }
  }
  return Status::Ok();
}

Status ReadNumber(const Json& object, const std::string& key, const std::string& path, double lo, double hi,
                  double* out, bool required) {
  const std::string where = Join(path, key);
  auto it = object.find(key);
  if (it == object.end()) return required ? Status::Error(where + ": required") : Status::Ok();
  if (!it->is_number()) return Status::Error(where + ": expected a number, got " + TypeName(*it));
  const double v = it->get<double>();
  if (!std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream os;
    os << where << ": " << v << " is out of range [" << lo << ", " << hi << "]";
    return Status::Error(os.str());
  }
  *out = v;
  return Status::Ok();
}

Status ReadInt(const Json& object, const std::string& key, const std::string& path, long lo, long hi,
               long* out, bool required) {
  const std::string where = Join(path, key);
  auto it = object.find(key);
  if (it == object.end()) return required ? Status::Error(where + ": required") : Status::Ok();
  if (!it->is_number_integer()) return Status::Error(where + ": expected an integer, got " + TypeName(*it));
  const long v = it->get<long>();
  if (v < lo || v > hi) {
    std::ostringstream os;
    os << where << ": " << v << " is out of range [" << lo << ", " << hi << "]";
    return Status::Error(os.str());
  }
  *out = v;
  return Status::Ok();
}

Status ReadString(const Json& object, const std::string& key, const std::string& path, std::string* out,
                  bool required) {
  const std::string where = Join(path, key);
  auto it = object.find(key);
  if (it == object.end()) return required ? Status::Error(where + ": required") : Status::Ok();
  if (!it->is_string()) return Status::Error(where + ": expected a string, got " + TypeName(*it));
  *out = it->get<std::string>();
  return Status::Ok();
}

Status ReadBool(const Json& object, const std::string& key, const std::string& path, bool* out,
                bool required) {
  const std::string where = Join(path, key);
  auto it = object.find(key);
  if (it == object.end()) return required ? Status::Error(where + ": required") : Status::Ok();
  if (!it->is_boolean()) return Status::Error(where + ": expected true or false, got " + TypeName(*it));
  *out = it->get<bool>();
  return Status::Ok();
}

}  // namespace socnav::json_util
