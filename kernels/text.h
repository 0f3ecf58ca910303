// Small text helpers shared by the kernels, the scene loaders, the server and the client: one
// home for printf-style formatting, the `%g` form of a double that every validation message
// quotes, whitespace trimming and reading a whole file.
//
//   std::string m = Format("duration %.9g s is outside [%g, %g] s", T, lo, hi);
//   std::string v = FormatG(0.1);            // "0.1", as printf's %g writes it
//   std::string token = Trim(" abc\n");      // "abc"
//   std::string bytes;
//   if (Status s = ReadFile(path, &bytes); !s.ok()) return s;
#pragma once

#include <string>

#include "kernels/status.h"

namespace rapidplan {

// printf-style formatting into a std::string of any length.
std::string Format(const char* format, ...) __attribute__((format(printf, 1, 2)));

// `value` as printf's "%g" writes it (six significant digits, "inf", "nan").
std::string FormatG(double value);

// `s` without leading and trailing spaces, tabs, carriage returns and newlines.
std::string Trim(const std::string& s);

// The whole file at `path`, bytes as they are, into `*contents`. NotFound "<path>: cannot open"
// when it cannot be opened, InvalidArgument "<path>: read error" when reading fails; `*contents`
// is untouched on failure.
Status ReadFile(const std::string& path, std::string* contents);

}  // namespace rapidplan
