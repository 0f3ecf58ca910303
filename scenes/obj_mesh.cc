#include "scenes/obj_mesh.h"

#include <charconv>
#include <cmath>
#include <vector>

#include "kernels/text.h"

namespace rapidplan {
namespace {

std::vector<std::string_view> SplitWhitespace(std::string_view line) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
  return tokens;
}

// from_chars is locale-independent (strtod is not); it rejects a leading '+', which OBJ writers
// occasionally emit.
template <typename T>
bool ParseNumber(std::string_view token, T* value) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), *value);
  return error == std::errc() && end == token.data() + token.size();
}

}  // namespace

Status ParseObjMesh(std::string_view text, std::string_view source_name, TriangleMesh* mesh) {
  TriangleMesh parsed;
  int line_number = 0;
  auto error = [&](const std::string& what) {
    return Status::InvalidArgument(std::string(source_name) + ":" + std::to_string(line_number) +
                                   ": " + what);
  };
  std::vector<int> face;
  while (!text.empty()) {
    ++line_number;
    const size_t end = text.find('\n');
    std::string_view line = text.substr(0, end);
    text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
    if (const size_t comment = line.find('#'); comment != std::string_view::npos) {
      line = line.substr(0, comment);
    }
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::vector<std::string_view> tokens = SplitWhitespace(line);
    if (tokens.empty()) continue;

    if (tokens[0] == "v") {
      if (tokens.size() < 4) {
        return error("a vertex needs 3 coordinates, found " + std::to_string(tokens.size() - 1));
      }
      Vec3 v;
      for (int k = 0; k < 3; ++k) {
        if (!ParseNumber(tokens[k + 1], &v[k]) || !std::isfinite(v[k])) {
          return error("vertex coordinate '" + std::string(tokens[k + 1]) +
                       "' is not a finite number");
        }
      }
      parsed.vertices_W.push_back(v);
    } else if (tokens[0] == "f") {
      if (tokens.size() < 4) {
        return error("a face needs at least 3 vertices, found " +
                     std::to_string(tokens.size() - 1));
      }
      face.clear();
      const int defined = static_cast<int>(parsed.vertices_W.size());
      for (size_t k = 1; k < tokens.size(); ++k) {
        const std::string_view reference = tokens[k].substr(0, tokens[k].find('/'));
        int index = 0;
        if (!ParseNumber(reference, &index)) {
          return error("face vertex '" + std::string(tokens[k]) + "' is not an index");
        }
        if (index == 0) return error("vertex index 0 is invalid (OBJ indices start at 1)");
        const int zero_based = index > 0 ? index - 1 : defined + index;
        if (zero_based < 0 || zero_based >= defined) {
          return error("vertex index " + std::to_string(index) + " is out of range (" +
                       std::to_string(defined) + " vertices defined before this line)");
        }
        face.push_back(zero_based);
      }
      for (size_t k = 1; k + 1 < face.size(); ++k) {
        parsed.triangles.emplace_back(face[0], face[k], face[k + 1]);
      }
    }
  }
  if (parsed.triangles.empty()) {
    return Status::InvalidArgument(std::string(source_name) + ": no faces");
  }
  *mesh = std::move(parsed);
  return Status::Ok();
}

Status ReadObjMeshFile(const std::string& path, TriangleMesh* mesh) {
  std::string contents;
  if (const Status read = ReadFile(path, &contents); !read.ok()) {
    if (read.code() == Status::Code::kNotFound) {
      return Status::NotFound("cannot open OBJ file '" + path + "'");
    }
    return Status::Internal("error reading OBJ file '" + path + "'");
  }
  return ParseObjMesh(contents, path, mesh);
}

}  // namespace rapidplan
