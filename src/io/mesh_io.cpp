#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <new>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <vector>

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>

#include "hyplan/core/check.hpp"
#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan {

namespace {

std::string lower_ext(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

// Checks a PLY file (by extension or a leading "ply") against the grammar of the format, header
// and body, before assimp sees it. assimp 5.2's PLY reader loops for ever, re-reading at end of
// file, when the file holds less than its header declares: on a header line such as
// `property l 0`, or a body with fewer elements than declared (both found by fuzz_mesh;
// tests/data/fuzz_regressions/mesh/). The body is walked as the header describes it (ASCII:
// whitespace-separated numbers; binary: the types' sizes, list counts read in the file's byte
// order), so every element the header promises must be there.
struct PlyProperty {
  bool list = false;
  int count_size = 0;  // list count type size [bytes]
  bool count_signed = false;
  int size = 0;        // scalar or list item size [bytes]
};
struct PlyElement {
  std::string name;
  unsigned long long count = 0;
  std::vector<PlyProperty> props;
};

int ply_type_size(const std::string& t, bool* is_signed = nullptr, bool* is_integer = nullptr) {
  struct T {
    const char* name;
    int size;
    bool sign, integer;
  };
  static const T kTypes[] = {
      {"char", 1, true, true},    {"uchar", 1, false, true},  {"short", 2, true, true},
      {"ushort", 2, false, true}, {"int", 4, true, true},     {"uint", 4, false, true},
      {"float", 4, true, false},  {"double", 8, true, false}, {"int8", 1, true, true},
      {"uint8", 1, false, true},  {"int16", 2, true, true},   {"uint16", 2, false, true},
      {"int32", 4, true, true},   {"uint32", 4, false, true}, {"float32", 4, true, false},
      {"float64", 8, true, false}};
  for (const T& k : kTypes)
    if (t == k.name) {
      if (is_signed) *is_signed = k.sign;
      if (is_integer) *is_integer = k.integer;
      return k.size;
    }
  return 0;
}

// An element or property name: a letter or '_' first, then letters, digits, '_' or '-'.
bool ply_name(const std::string& n) {
  if (n.empty() || !(std::isalpha(static_cast<unsigned char>(n[0])) || n[0] == '_')) return false;
  return std::all_of(n.begin(), n.end(), [](char ch) {
    const auto u = static_cast<unsigned char>(ch);
    return std::isalnum(u) || ch == '_' || ch == '-';
  });
}

void check_ply(const std::filesystem::path& path, const std::string& name) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::getline(in, line);
  // assimp picks the reader by extension first, then by content (a leading "ply" token)
  const std::string ext = lower_ext(path);
  if (ext != ".ply" && (ext == ".stl" || ext == ".obj" || line.rfind("ply", 0) != 0)) return;
  const std::string where = "read_triangle_mesh: " + name + ": PLY";
  if (!line.empty() && line.back() == '\r') line.pop_back();
  HYPLAN_THROW_UNLESS(line == "ply", where << ": expected the first line \"ply\"");
  int number = 1;
  std::string format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (!ended && std::getline(in, line)) {
    ++number;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t'))
      line.pop_back();  // CRLF files and trailing blanks
    std::istringstream ls(line);
    std::string kw, a, b, c, extra;
    ls >> kw;
    bool ok = false;
    if (kw == "end_header") {
      ok = line == "end_header";  // nothing else on the line: the body starts after its newline
      ended = ok;
    } else if (kw == "comment" || kw == "obj_info") {
      ok = true;
    } else if (kw == "format") {
      ok = format.empty() && bool(ls >> a >> b) && !(ls >> extra) &&
           (a == "ascii" || a == "binary_little_endian" || a == "binary_big_endian");
      if (ok) format = a;
    } else if (kw == "element") {
      long long count = -1;
      // names are words: assimp reads a name such as "100000000001018448615\xe0955" as a count
      // and asks for 64 GB (fuzz finding, tests/data/fuzz_regressions/mesh)
      ok = bool(ls >> a >> count) && count >= 0 && !(ls >> extra) && ply_name(a);
      if (ok) elements.push_back({a, static_cast<unsigned long long>(count), {}});
    } else if (kw == "property") {
      PlyProperty pr;
      bool integer = false;
      if (ls >> a && a == "list") {
        pr.list = true;
        ok = bool(ls >> a >> b >> c) && !(ls >> extra) && !elements.empty() && ply_name(c);
        pr.count_size = ok ? ply_type_size(a, &pr.count_signed, &integer) : 0;
        pr.size = ok ? ply_type_size(b) : 0;
        ok = ok && pr.count_size > 0 && integer && pr.size > 0;
      } else {
        ok = bool(ls >> b) && !(ls >> extra) && !elements.empty() && ply_name(b);
        pr.size = ok ? ply_type_size(a) : 0;
        ok = ok && pr.size > 0;
      }
      if (ok) elements.back().props.push_back(pr);
    }
    HYPLAN_THROW_UNLESS(ok, where << " header line " << number
                                  << ": expected format/element/property/comment/end_header, got \""
                                  << line.substr(0, 80) << "\"");
  }
  HYPLAN_THROW_UNLESS(ended, where << " header without end_header");
  HYPLAN_THROW_UNLESS(!format.empty(), where << " header without a format line");
  for (const PlyElement& e : elements)
    HYPLAN_THROW_UNLESS(e.count == 0 || !e.props.empty(),
                        where << ": element '" << e.name << "' has " << e.count
                              << " entries but no properties");
  const std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto short_body = [&](const PlyElement& e, unsigned long long i) {
    HYPLAN_THROW_UNLESS(false, where << ": the body ends in element '" << e.name << "' entry " << i
                                     << " of " << e.count << " declared by the header");
  };
  if (format == "ascii") {
    // one element entry per line, as assimp reads it (a line short of tokens, or fewer lines than
    // entries, sends its reader past the end of the file)
    std::istringstream body_in(body);
    std::string text;
    long long line_no = number;
    auto next_line = [&]() {
      while (std::getline(body_in, text)) {
        ++line_no;
        if (text.find_first_not_of(" \t\r") != std::string::npos) return true;
      }
      return false;
    };
    for (const PlyElement& e : elements)
      for (unsigned long long i = 0; i < e.count; ++i) {
        if (!next_line()) short_body(e, i);
        std::istringstream ls(text);
        std::string tok;
        // next token of the entry's line as a number; false when the line has no more
        auto next = [&](double& v) {
          if (!(ls >> tok)) return false;
          char* stop = nullptr;
          v = std::strtod(tok.c_str(), &stop);
          HYPLAN_THROW_UNLESS(stop == tok.c_str() + tok.size() && std::isfinite(v),
                              where << " line " << line_no << ": expected a number, got \""
                                    << tok.substr(0, 40) << "\"");
          return true;
        };
        auto short_line = [&] {
          HYPLAN_THROW_UNLESS(false, where << " line " << line_no << ": element '" << e.name
                                           << "' entry " << i << " of " << e.count
                                           << " has fewer values than the header declares");
        };
        for (const PlyProperty& pr : e.props) {
          double v = 0;
          if (!next(v)) short_line();
          if (!pr.list) continue;
          HYPLAN_THROW_UNLESS(v >= 0 && v == std::floor(v) && v <= static_cast<double>(text.size()),
                              where << " line " << line_no << ": element '" << e.name << "' entry "
                                    << i << ": expected a list length (a whole number >= 0), got "
                                    << v);
          for (long long k = 0; k < static_cast<long long>(v); ++k) {
            double item = 0;
            if (!next(item)) short_line();
          }
        }
      }
    return;
  }
  const bool big = format == "binary_big_endian";
  std::size_t at = 0;
  for (const PlyElement& e : elements)
    for (unsigned long long i = 0; i < e.count; ++i)
      for (const PlyProperty& pr : e.props) {
        if (!pr.list) {
          if (body.size() - at < static_cast<std::size_t>(pr.size)) short_body(e, i);
          at += static_cast<std::size_t>(pr.size);
          continue;
        }
        if (body.size() - at < static_cast<std::size_t>(pr.count_size)) short_body(e, i);
        unsigned long long raw = 0;
        for (int k = 0; k < pr.count_size; ++k) {
          const unsigned char byte = static_cast<unsigned char>(body[at + (big ? k : pr.count_size - 1 - k)]);
          raw = (raw << 8) | byte;
        }
        at += static_cast<std::size_t>(pr.count_size);
        const bool negative = pr.count_signed && (raw >> (8 * pr.count_size - 1)) != 0;
        HYPLAN_THROW_UNLESS(!negative, where << ": element '" << e.name << "' entry " << i
                                             << ": negative list length");
        if ((body.size() - at) / static_cast<std::size_t>(pr.size) < raw) short_body(e, i);
        at += static_cast<std::size_t>(raw) * static_cast<std::size_t>(pr.size);
      }
}

double bbox_diag2(const MatX3& V) {
  if (V.rows() == 0) return 0.0;
  return (V.colwise().maxCoeff() - V.colwise().minCoeff()).squaredNorm();
}

double tri_area(const MatX3& V, int i, int j, int k) {
  const Vec3 a = V.row(i).transpose(), b = V.row(j).transpose(), c = V.row(k).transpose();
  return 0.5 * (b - a).cross(c - a).norm();
}

// merge the meshes of the node tree with their accumulated transforms
void collect_node(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent,
                  std::vector<Vec3>& verts, std::vector<std::array<int, 3>>& faces) {
  const aiMatrix4x4 X = parent * node->mTransformation;
  for (unsigned m = 0; m < node->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[node->mMeshes[m]];
    const int base = static_cast<int>(verts.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D p = X * mesh->mVertices[v];
      verts.emplace_back(double(p.x), double(p.y), double(p.z));
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines are not surface
      faces.push_back({base + int(face.mIndices[0]), base + int(face.mIndices[1]),
                       base + int(face.mIndices[2])});
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c)
    collect_node(scene, node->mChildren[c], X, verts, faces);
}

TriangleMesh remove_faces(const TriangleMesh& mesh, const std::vector<char>& keep) {
  TriangleMesh out;
  const int nf = int(std::count(keep.begin(), keep.end(), char(1)));
  out.F.resize(nf, 3);
  int r = 0;
  for (int f = 0; f < mesh.F.rows(); ++f)
    if (keep[f]) out.F.row(r++) = mesh.F.row(f);
  out.V = mesh.V;
  return weld_identical_vertices(out);
}

// builds a one-mesh assimp scene owning copies of the data
std::unique_ptr<aiScene> make_scene(const TriangleMesh& mesh) {
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  scene->mRootNode->mName = aiString("hyplan_mesh");
  scene->mRootNode->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1]{0};
  scene->mNumMaterials = 1;
  scene->mMaterials = new aiMaterial* [1] { new aiMaterial() };
  scene->mNumMeshes = 1;
  scene->mMeshes = new aiMesh* [1] { new aiMesh() };
  aiMesh* m = scene->mMeshes[0];
  m->mName = aiString("hyplan_mesh");
  m->mMaterialIndex = 0;
  m->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  m->mNumVertices = unsigned(mesh.V.rows());
  m->mVertices = new aiVector3D[m->mNumVertices];
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    m->mVertices[i] =
        aiVector3D(ai_real(mesh.V(i, 0)), ai_real(mesh.V(i, 1)), ai_real(mesh.V(i, 2)));
  m->mNumFaces = unsigned(mesh.F.rows());
  m->mFaces = new aiFace[m->mNumFaces];
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    m->mFaces[f].mNumIndices = 3;
    m->mFaces[f].mIndices =
        new unsigned[3]{unsigned(mesh.F(f, 0)), unsigned(mesh.F(f, 1)), unsigned(mesh.F(f, 2))};
  }
  return scene;
}

void export_scene(const std::filesystem::path& path, const TriangleMesh& mesh, const char* format) {
  validate_triangle_mesh(mesh, "write_triangle_mesh: " + path.string());
  HYPLAN_THROW_UNLESS(mesh.F.rows() > 0,
                      "write_triangle_mesh: " << path.string() << ": expected at least one face");
  std::unique_ptr<aiScene> scene = make_scene(mesh);
  Assimp::Exporter exporter;
  const aiReturn rc = exporter.Export(scene.get(), format, path.string());
  HYPLAN_THROW_UNLESS(rc == aiReturn_SUCCESS,
                      "write_triangle_mesh: " << path.string() << ": assimp export (" << format
                                              << ") failed: " << exporter.GetErrorString());
}

}  // namespace

void validate_triangle_mesh(const TriangleMesh& mesh, const std::string& what) {
  HYPLAN_THROW_UNLESS(mesh.V.allFinite(),
                      what << ": expected finite vertex coordinates, got NaN/Inf");
  const int nv = int(mesh.V.rows());
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      HYPLAN_THROW_UNLESS(
          mesh.F(f, c) >= 0 && mesh.F(f, c) < nv,
          what << ": face " << f << " index " << mesh.F(f, c) << " out of range [0, " << nv << ")");
}

TriangleMesh read_triangle_mesh(const std::filesystem::path& path, const MeshReadOptions& opts) {
  const std::string name = path.string();
  std::error_code ec;
  HYPLAN_THROW_UNLESS(std::filesystem::is_regular_file(path, ec),
                      "read_triangle_mesh: " << name << ": file not found (or not a regular file)");
  HYPLAN_THROW_UNLESS(std::isfinite(opts.scale) && opts.scale > 0,
                      "read_triangle_mesh: scale: expected > 0, got " << opts.scale);

  check_ply(path, name);

  Assimp::Importer importer;
  // normals, texture coordinates and colours would keep STL's per-face vertices apart
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS |
                                  aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                  aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS);
  // Import and validate first, post-process second. An importer can leave a mesh whose
  // mPrimitiveTypes disagree with its faces (a PLY face with a garbage index count: "polygon" with
  // only triangles); assimp's Triangulate step then hits an ai_assert and aborts the process (fuzz
  // finding, tests/data/fuzz_regressions/mesh). The types are recomputed from the faces in between.
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(name, aiProcess_ValidateDataStructure);
  } catch (const std::bad_alloc&) {  // an importer sized a buffer from a corrupt count
    HYPLAN_THROW_UNLESS(false, "read_triangle_mesh: " << name
                                                      << ": the file asks for more memory than "
                                                         "this machine has (corrupt element count?)");
  }
  auto require_scene = [&] {
    HYPLAN_THROW_UNLESS(
        scene != nullptr && scene->mRootNode != nullptr,
        "read_triangle_mesh: " << name << ": cannot read: " << importer.GetErrorString());
  };
  require_scene();
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    aiMesh* mesh = scene->mMeshes[m];  // owned by the importer, which post-processes it below
    unsigned types = 0;
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const unsigned n = mesh->mFaces[f].mNumIndices;
      HYPLAN_THROW_UNLESS(n > 0, "read_triangle_mesh: " << name << ": mesh " << m << " face " << f
                                                        << " has no vertex indices");
      types |= n == 1 ? aiPrimitiveType_POINT
               : n == 2 ? aiPrimitiveType_LINE
               : n == 3 ? aiPrimitiveType_TRIANGLE
                        : aiPrimitiveType_POLYGON;
    }
    mesh->mPrimitiveTypes = types;
  }
  scene = importer.ApplyPostProcessing(aiProcess_RemoveComponent | aiProcess_Triangulate |
                                       aiProcess_JoinIdenticalVertices);
  require_scene();

  std::vector<Vec3> verts;
  std::vector<std::array<int, 3>> faces;
  collect_node(scene, scene->mRootNode, aiMatrix4x4(), verts, faces);
  HYPLAN_THROW_UNLESS(!faces.empty(), "read_triangle_mesh: " << name
                                                             << ": expected triangles, got none ("
                                                             << verts.size() << " vertices)");

  TriangleMesh raw;
  raw.V.resize(Eigen::Index(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) raw.V.row(Eigen::Index(i)) = verts[i].transpose();
  raw.F.resize(Eigen::Index(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    raw.F.row(Eigen::Index(f)) << faces[f][0], faces[f][1], faces[f][2];

  for (Eigen::Index i = 0; i < raw.V.rows(); ++i)
    HYPLAN_THROW_UNLESS(raw.V.row(i).allFinite(),
                        "read_triangle_mesh: " << name << ": expected finite coordinates, vertex "
                                               << i << " is (" << raw.V(i, 0) << ", " << raw.V(i, 1)
                                               << ", " << raw.V(i, 2) << ")");
  raw.V *= opts.scale;

  // assimp welds within one aiMesh only; this welds across meshes too
  TriangleMesh mesh = weld_identical_vertices(raw);

  const double tol = opts.rel_area_tol * bbox_diag2(mesh.V);
  std::vector<char> keep(size_t(mesh.F.rows()), 1);
  int degenerate = 0;
  Eigen::Index first_bad = -1;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (tri_area(mesh.V, mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2)) <= tol) {
      keep[size_t(f)] = 0;
      if (degenerate++ == 0) first_bad = f;
    }
  }
  if (degenerate > 0) {
    HYPLAN_THROW_UNLESS(
        opts.drop_degenerate_faces,
        "read_triangle_mesh: " << name << ": expected non-degenerate triangles, got " << degenerate
                               << " of " << mesh.F.rows() << " faces with zero area (first: face "
                               << first_bad << "); set drop_degenerate_faces to drop them");
    mesh = remove_faces(mesh, keep);
    HYPLAN_THROW_UNLESS(mesh.F.rows() > 0,
                        "read_triangle_mesh: " << name << ": all faces are degenerate");
  }
  return mesh;
}

void write_triangle_mesh(const std::filesystem::path& path, const TriangleMesh& mesh) {
  const std::string ext = lower_ext(path);
  const char* format = nullptr;
  if (ext == ".stl")
    format = "stlb";
  else if (ext == ".obj")
    format = "objnomtl";
  else if (ext == ".ply")
    format = "ply";
  else if (ext == ".glb")
    format = "glb2";
  else if (ext == ".gltf")
    format = "gltf2";
  HYPLAN_THROW_UNLESS(
      format != nullptr,
      "write_triangle_mesh: " << path.string()
                              << ": expected extension .stl, .obj, .ply, .glb or .gltf, got '"
                              << ext << "'");
  export_scene(path, mesh, format);
}

void write_triangle_mesh_ascii_stl(const std::filesystem::path& path, const TriangleMesh& mesh) {
  export_scene(path, mesh, "stl");
}

TriangleMesh weld_identical_vertices(const TriangleMesh& mesh) {
  // +0.0 folds -0.0 onto 0.0 so the two compare (and weld) equal
  using Key = std::array<double, 3>;
  std::map<Key, int> index;
  std::vector<int> remap(size_t(mesh.V.rows()), -1);
  std::vector<Eigen::Index> order;
  TriangleMesh out;
  out.F.resize(mesh.F.rows(), 3);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.F(f, c);
      if (remap[size_t(v)] < 0) {
        const Key k{mesh.V(v, 0) + 0.0, mesh.V(v, 1) + 0.0, mesh.V(v, 2) + 0.0};
        auto [it, inserted] = index.try_emplace(k, int(order.size()));
        if (inserted) order.push_back(v);
        remap[size_t(v)] = it->second;
      }
      out.F(f, c) = remap[size_t(v)];
    }
  }
  out.V.resize(Eigen::Index(order.size()), 3);
  for (size_t i = 0; i < order.size(); ++i) out.V.row(Eigen::Index(i)) = mesh.V.row(order[i]);
  return out;
}

TriangleMesh canonical_order(const TriangleMesh& mesh) {
  const Eigen::Index nv = mesh.V.rows();
  std::vector<int> perm(static_cast<size_t>(nv));
  std::iota(perm.begin(), perm.end(), 0);
  std::stable_sort(perm.begin(), perm.end(), [&](int a, int b) {
    for (int c = 0; c < 3; ++c) {
      if (mesh.V(a, c) < mesh.V(b, c)) return true;
      if (mesh.V(a, c) > mesh.V(b, c)) return false;
    }
    return false;
  });
  std::vector<int> rank(static_cast<size_t>(nv));
  TriangleMesh out;
  out.V.resize(nv, 3);
  for (Eigen::Index i = 0; i < nv; ++i) {
    rank[size_t(perm[size_t(i)])] = int(i);
    out.V.row(i) = mesh.V.row(perm[size_t(i)]);
  }
  std::vector<std::array<int, 3>> faces(size_t(mesh.F.rows()));
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    std::array<int, 3> t{rank[size_t(mesh.F(f, 0))], rank[size_t(mesh.F(f, 1))],
                         rank[size_t(mesh.F(f, 2))]};
    // rotate, keeping the cyclic order (orientation)
    const int m = int(std::min_element(t.begin(), t.end()) - t.begin());
    faces[size_t(f)] = {t[size_t(m)], t[size_t((m + 1) % 3)], t[size_t((m + 2) % 3)]};
  }
  std::sort(faces.begin(), faces.end());
  out.F.resize(mesh.F.rows(), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    out.F.row(Eigen::Index(f)) << faces[f][0], faces[f][1], faces[f][2];
  return out;
}

bool same_mesh_up_to_order(const TriangleMesh& a, const TriangleMesh& b, double tol) {
  const Eigen::Index nv = a.V.rows();
  if (nv != b.V.rows() || a.F.rows() != b.F.rows()) return false;
  // match each vertex of a to the nearest unused vertex of b within tol (max norm), scanning b
  // sorted by x; exact lexicographic ordering would flip on near-ties
  std::vector<int> bx(static_cast<size_t>(nv));
  std::iota(bx.begin(), bx.end(), 0);
  std::sort(bx.begin(), bx.end(), [&](int i, int j) { return b.V(i, 0) < b.V(j, 0); });
  std::vector<double> xs(bx.size());
  for (size_t i = 0; i < bx.size(); ++i) xs[i] = b.V(bx[i], 0);
  std::vector<int> match(static_cast<size_t>(nv), -1);
  std::vector<char> used(static_cast<size_t>(nv), 0);
  for (Eigen::Index i = 0; i < nv; ++i) {
    const double x = a.V(i, 0);
    auto it = std::lower_bound(xs.begin(), xs.end(), x - tol);
    int best = -1;
    double best_d = tol;
    for (size_t k = size_t(it - xs.begin()); k < xs.size() && xs[k] <= x + tol; ++k) {
      const int j = bx[k];
      if (used[size_t(j)]) continue;
      const double d = (a.V.row(i) - b.V.row(j)).cwiseAbs().maxCoeff();
      if (d <= best_d && (best < 0 || d < best_d || j < best)) {
        best = j;
        best_d = d;
      }
    }
    if (best < 0) return false;
    used[size_t(best)] = 1;
    match[size_t(i)] = best;
  }
  TriangleMesh am;
  am.V = b.V;
  am.F.resize(a.F.rows(), 3);
  for (Eigen::Index f = 0; f < a.F.rows(); ++f)
    for (int c = 0; c < 3; ++c) am.F(f, c) = match[size_t(a.F(f, c))];
  return canonical_order(am).F == canonical_order(b).F;
}

VecX face_areas(const TriangleMesh& mesh) {
  VecX A(mesh.F.rows());
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    A[f] = tri_area(mesh.V, mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2));
  return A;
}

std::string MeshCheckReport::summary() const {
  std::ostringstream s;
  s << num_vertices << " vertices, " << num_faces << " faces, " << boundary_edges
    << " boundary edges, " << nonmanifold_edges << " non-manifold edges, " << inconsistent_edges
    << " inconsistently oriented edges, " << degenerate_faces << " degenerate faces, orientation "
    << (orientation_consistent ? "consistent" : "inconsistent") << ", signed volume "
    << signed_volume << " m^3";
  return s.str();
}

MeshCheckReport mesh_check(const TriangleMesh& mesh, double rel_area_tol) {
  validate_triangle_mesh(mesh, "mesh_check");
  MeshCheckReport r;
  r.num_vertices = int(mesh.V.rows());
  r.num_faces = int(mesh.F.rows());
  // per undirected edge (lo, hi): how often it is traversed lo→hi and hi→lo
  struct Uses {
    int fwd = 0, bwd = 0;
  };
  std::unordered_map<std::uint64_t, Uses> edges;
  edges.reserve(size_t(3 * mesh.F.rows()));
  const double tol = rel_area_tol * bbox_diag2(mesh.V);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const int i = mesh.F(f, 0), j = mesh.F(f, 1), k = mesh.F(f, 2);
    if (i == j || j == k || k == i || tri_area(mesh.V, i, j, k) <= tol) ++r.degenerate_faces;
    const Vec3 a = mesh.V.row(i).transpose(), b = mesh.V.row(j).transpose(),
               c = mesh.V.row(k).transpose();
    r.signed_volume += a.dot(b.cross(c)) / 6.0;
    const int e[3][2] = {{i, j}, {j, k}, {k, i}};
    for (const auto& uv : e) {
      if (uv[0] == uv[1]) continue;
      const auto lo = std::uint64_t(std::min(uv[0], uv[1])),
                 hi = std::uint64_t(std::max(uv[0], uv[1]));
      Uses& u = edges[(lo << 32) | hi];
      (uv[0] < uv[1] ? u.fwd : u.bwd)++;
    }
  }
  for (const auto& [key, u] : edges) {
    const int n = u.fwd + u.bwd;
    if (n == 1)
      ++r.boundary_edges;
    else if (n > 2)
      ++r.nonmanifold_edges;
    else if (u.fwd != 1)
      ++r.inconsistent_edges;
  }
  r.orientation_consistent = r.inconsistent_edges == 0;
  return r;
}

void require_closed_manifold(const TriangleMesh& mesh, const std::string& what) {
  const MeshCheckReport r = mesh_check(mesh);
  HYPLAN_THROW_UNLESS(r.closed_manifold(),
                      what << ": expected a closed manifold triangle mesh (every edge shared by "
                              "exactly two consistently oriented faces), got "
                           << r.summary());
}

}  // namespace hyplan
