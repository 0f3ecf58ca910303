// A small status type for the boundaries of rapidplan (loaders, validation): ok, or a code with a
// human message that names what is wrong, e.g. `obstacles[3].sphere.radius must be positive`.
// Nothing in rapidplan throws across a public boundary; functions that can fail return a Status or
// fill an output and return one.
#pragma once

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

}  // namespace rapidplan
