// Private helpers: checked access to wire integers in a parsed JSON object (client codec and
// simulator). Every helper throws wirejson::Fail with a one-line reason; callers turn it into a
// Status or a refusal. Not installed.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot::wirejson {

struct Fail {
  std::string what;
};

inline const nlohmann::json* member(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

/// An integer wire value in [lo, hi].
inline std::int64_t as_int(const nlohmann::json& v, const std::string& what, std::int64_t lo,
                           std::int64_t hi) {
  if (!v.is_number_integer()) throw Fail{"'" + what + "' is not an integer"};
  std::int64_t x = 0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) throw Fail{"'" + what + "' out of range"};
    x = static_cast<std::int64_t>(u);
  } else {
    x = v.get<std::int64_t>();
  }
  if (x < lo || x > hi) throw Fail{"'" + what + "' out of range"};
  return x;
}

/// Member `key` as an integer in [lo, hi]; `fallback` when absent (required when no fallback).
inline std::int64_t get_int(const nlohmann::json& j, const char* key, std::int64_t lo,
                            std::int64_t hi, std::optional<std::int64_t> fallback = std::nullopt) {
  const nlohmann::json* v = member(j, key);
  if (v == nullptr) {
    if (fallback) return *fallback;
    throw Fail{std::string("'") + key + "' missing"};
  }
  return as_int(*v, key, lo, hi);
}

inline bool get_bool(const nlohmann::json& j, const char* key,
                     std::optional<bool> fallback = std::nullopt) {
  const nlohmann::json* v = member(j, key);
  if (v == nullptr) {
    if (fallback) return *fallback;
    throw Fail{std::string("'") + key + "' missing"};
  }
  if (v->is_boolean()) return v->get<bool>();
  // RealMan's C clients write some flags as 0/1 integers.
  if (v->is_number_integer()) return as_int(*v, key, 0, 1) != 0;
  throw Fail{std::string("'") + key + "' is not a boolean"};
}

/// Member `key` as an array of exactly N wire integers (each within the 32-bit wire range).
template <std::size_t N>
std::array<std::int64_t, N> get_int_array(const nlohmann::json& j, const char* key) {
  const nlohmann::json* v = member(j, key);
  if (v == nullptr) throw Fail{std::string("'") + key + "' missing"};
  if (!v->is_array() || v->size() != N) {
    throw Fail{std::string("'") + key + "' must be an array of " + std::to_string(N) + " integers"};
  }
  std::array<std::int64_t, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    out[i] = as_int((*v)[i], std::string(key) + "[" + std::to_string(i) + "]", -wire::kMaxWire,
                    wire::kMaxWire);
  }
  return out;
}

}  // namespace scrubplan::robot::wirejson
