// Triangle meshes from Wavefront OBJ files, as static obstacles for the ground truth
// (kernels/ground_truth.h) so a user can check trajectories against a real model. The fast checker
// cannot use them: it needs convex pieces.
//
// The subset read: `v x y z [w ...]` vertex lines (coordinates in metres, the world frame; extra
// values such as w or vertex colours are ignored) and `f` face lines of three or more vertex
// references `i`, `i/t`, `i//n` or `i/t/n`, where i is 1-based, or negative to count back from the
// latest vertex (-1 is the vertex defined just before the line); texture and normal indices are
// ignored. A face must refer to vertices defined before it. Polygons are fan-triangulated from
// their first vertex, which is exact for convex planar polygons. Every other line (comments, vt,
// vn, vp, o, g, s, usemtl, mtllib, l, p, ...) is ignored. Errors name the source and line number,
// e.g. `cube.obj:12: vertex index 9 is out of range (8 vertices defined before this line)`.
//
// Example:
//   TriangleMesh mesh;
//   Status s = ReadObjMeshFile("models/pillar.obj", &mesh);
//   if (!s.ok()) return s;
//   std::unique_ptr<GroundTruth> truth;
//   s = GroundTruth::Create(scene, {mesh}, &truth);
#pragma once

#include <string>
#include <string_view>

#include "kernels/ground_truth.h"
#include "kernels/status.h"

namespace rapidplan {

// Parses OBJ text; `source_name` (a file name) prefixes error messages. Replaces *mesh on success.
Status ParseObjMesh(std::string_view text, std::string_view source_name, TriangleMesh* mesh);

// Reads and parses the OBJ file at `path` (NotFound when it cannot be opened).
Status ReadObjMeshFile(const std::string& path, TriangleMesh* mesh);

}  // namespace rapidplan
