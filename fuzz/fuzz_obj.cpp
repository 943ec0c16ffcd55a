// libFuzzer target: scrubplan::io::parse_obj (tinyobjloader plus scrubplan's checks). Invariants:
// every triangle indexes existing vertices, the vertices are finite, and the bookkeeping vectors
// (source vertex, source face, group) have one entry per vertex or triangle.
#include "fuzz_check.hpp"
#include "scrubplan/io/obj.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_obj(fuzz::bytes(data, size), "fuzz.obj");
  if (!r.ok()) return 0;
  const io::ObjMesh& m = r.value();
  fuzz::check(m.mesh.triangle_count() > 0, "a parsed mesh has faces");
  fuzz::check(m.source_vertex.size() == m.mesh.vertex_count(), "one source a vertex");
  fuzz::check(m.source_face.size() == m.mesh.triangle_count(), "one face a triangle");
  fuzz::check(m.triangle_group.size() == m.mesh.triangle_count(), "one group a triangle");
  for (const auto& v : m.mesh.vertices) fuzz::check(v.allFinite(), "finite vertices");
  for (std::size_t t = 0; t < m.mesh.triangle_count(); ++t) {
    for (const std::uint32_t i : m.mesh.triangles[t]) {
      fuzz::check(i < m.mesh.vertex_count(), "triangle corner indexes a vertex");
    }
    fuzz::check(m.triangle_group[t] < m.group_names.size(), "group index in range");
  }
  return 0;
}
