// A small status type for the boundaries of rapidplan (loaders, validation): ok, or a code with a
// human message that names what is wrong, e.g. `obstacles[3].sphere.radius must be positive`.
// Nothing in rapidplan throws across a public boundary; functions that can fail return a Status,
// a StatusOr<T> (the value or why there is none), or fill an output and return a Status.
//
// Example:
//   StatusOr<double> r = ParseRadius(text);
//   if (!r.ok()) return r.status();
//   use(*r);
//   std::cerr << status;  // "INVALID_ARGUMENT: limits.radius must not be negative, got -1"
#pragma once

#include <cassert>
#include <optional>
#include <ostream>
#include <string>
#include <utility>

namespace rapidplan {

class [[nodiscard]] Status {
 public:
  enum class Code { kOk, kInvalidArgument, kUnimplemented, kNotFound, kAborted, kInternal };

  Status() = default;
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string m) { return Status(Code::kInvalidArgument, std::move(m)); }
  static Status Unimplemented(std::string m) { return Status(Code::kUnimplemented, std::move(m)); }
  static Status NotFound(std::string m) { return Status(Code::kNotFound, std::move(m)); }
  static Status Aborted(std::string m) { return Status(Code::kAborted, std::move(m)); }
  static Status Internal(std::string m) { return Status(Code::kInternal, std::move(m)); }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }

 private:
  Code code_ = Code::kOk;
  std::string message_;
};

inline const char* ToString(Status::Code code) {
  switch (code) {
    case Status::Code::kOk: return "OK";
    case Status::Code::kInvalidArgument: return "INVALID_ARGUMENT";
    case Status::Code::kUnimplemented: return "UNIMPLEMENTED";
    case Status::Code::kNotFound: return "NOT_FOUND";
    case Status::Code::kAborted: return "ABORTED";
    case Status::Code::kInternal: return "INTERNAL";
  }
  return "UNKNOWN";
}

inline std::ostream& operator<<(std::ostream& out, const Status& status) {
  out << ToString(status.code());
  if (!status.ok()) out << ": " << status.message();
  return out;
}

// A value, or the non-ok Status that says why there is none. Reading the value of a StatusOr
// that holds none is a programming error (asserted in debug builds).
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit, as a return value
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT
    assert(!status_.ok() && "a StatusOr without a value needs a non-ok Status");
    if (status_.ok()) status_ = Status::Internal("StatusOr made from an ok Status without a value");
  }

  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }

  const T& value() const& { return Checked(); }
  T& value() & { return Checked(); }
  T&& value() && { return std::move(Checked()); }
  const T& operator*() const& { return Checked(); }
  T& operator*() & { return Checked(); }
  const T* operator->() const { return &Checked(); }
  T* operator->() { return &Checked(); }

 private:
  const T& Checked() const {
    assert(value_.has_value());
    return *value_;
  }
  T& Checked() {
    assert(value_.has_value());
    return *value_;
  }

  Status status_;  // ok when value_ is set
  std::optional<T> value_;
};

}  // namespace rapidplan
