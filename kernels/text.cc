#include "kernels/text.h"

#include <cstdarg>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <utility>

namespace rapidplan {

std::string Format(const char* format, ...) {
  va_list args;
  va_start(args, format);
  va_list again;
  va_copy(again, args);
  char buffer[512];
  const int length = std::vsnprintf(buffer, sizeof buffer, format, args);
  va_end(args);
  std::string out;
  if (length >= 0 && static_cast<size_t>(length) < sizeof buffer) {
    out.assign(buffer, static_cast<size_t>(length));
  } else if (length >= 0) {
    // Longer than the stack buffer: format again into a string of the exact size.
    out.resize(static_cast<size_t>(length) + 1);
    std::vsnprintf(out.data(), out.size(), format, again);
    out.resize(static_cast<size_t>(length));
  }
  va_end(again);
  return out;
}

std::string FormatG(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", value);
  return buffer;
}

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  const size_t end = s.find_last_not_of(" \t\r\n");
  return s.substr(begin, end - begin + 1);
}

Status ReadFile(const std::string& path, std::string* contents) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return Status::NotFound(path + ": cannot open");
  std::ostringstream content;
  content << file.rdbuf();
  if (file.bad()) return Status::InvalidArgument(path + ": read error");
  *contents = std::move(content).str();
  return Status::Ok();
}

}  // namespace rapidplan
