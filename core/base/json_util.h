// Strict reading of JSON objects: unknown keys are errors, every error names the field path.
#pragma once

#include <initializer_list>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::json_util {

using Json = nlohmann::json;

// Returns an error naming the first key of `object` (at `path`) not among `allowed`.
Status CheckKeys(const Json& object, const std::string& path, std::initializer_list<const char*> allowed);

// Reads a required or optional number into `out`, checking [lo, hi]. Errors name `path`.
Status ReadNumber(const Json& object, const std::string& key, const std::string& path, double lo, double hi,
                  double* out, bool required);
Status ReadInt(const Json& object, const std::string& key, const std::string& path, long lo, long hi,
               long* out, bool required);
Status ReadString(const Json& object, const std::string& key, const std::string& path, std::string* out,
                  bool required);
Status ReadBool(const Json& object, const std::string& key, const std::string& path, bool* out,
                bool required);

// One optional field of a parameter object, read into `number`, or into `integer` (then an integer is
// required), when present; checked against [lo, hi].
struct NumberField {
  const char* key;
  double* number = nullptr;
  int* integer = nullptr;
  double lo = -1e6, hi = 1e6;
};

// Reads a parameter object made of optional numeric fields (a policy's "params"): null keeps every default;
// anything else must be an object whose keys are all among `fields`. Errors name `path` and the field.
Status ReadNumberFields(const Json& object, const std::string& path, std::initializer_list<NumberField> fields);

// "path.key" or "key" when path is empty.
std::string Join(const std::string& path, const std::string& key);
std::string Join(const std::string& path, size_t index);

// The JSON type name, for messages ("expected a number, got a string").
const char* TypeName(const Json& value);

}  // namespace socnav::json_util
