#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <system_error>

#include <unistd.h>

#include "hyplan/core/check.hpp"
#include "hyplan/io/vtk.hpp"

namespace hyplan {

namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// shortest representation that parses back to the same double
void put_double(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  HYPLAN_DEMAND(r.ec == std::errc());
  out.append(buf, r.ptr);
}

void put_int(std::string& out, long long v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  HYPLAN_DEMAND(r.ec == std::errc());
  out.append(buf, r.ptr);
}

template <typename Derived>
void require_finite(const Eigen::DenseBase<Derived>& a, const std::string& file,
                    const std::string& array) {
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      HYPLAN_THROW_UNLESS(std::isfinite(a(i, j)),
                          file << ": array '" << array << "': expected finite values, got "
                               << a(i, j) << " at row " << i << ", column " << j);
}

void check_fields(const std::vector<VtkField>& fields, Eigen::Index rows, const std::string& file,
                  const char* where) {
  std::set<std::string> names;
  for (const VtkField& f : fields) {
    HYPLAN_THROW_UNLESS(!f.name.empty(),
                        file << ": " << where << ": expected a non-empty array name");
    HYPLAN_THROW_UNLESS(names.insert(f.name).second,
                        file << ": " << where << ": duplicate array name '" << f.name << "'");
    HYPLAN_THROW_UNLESS(f.values.rows() == rows && f.values.cols() >= 1,
                        file << ": " << where << " array '" << f.name << "': expected " << rows
                             << " rows and ≥ 1 column, got " << f.values.rows() << "×"
                             << f.values.cols());
    require_finite(f.values, file, f.name);
  }
}

void check_index(long long idx, Eigen::Index n, const std::string& file, const char* what,
                 Eigen::Index cell) {
  HYPLAN_THROW_UNLESS(idx >= 0 && idx < n, file << ": " << what << " " << cell << ": point index "
                                                << idx << " out of range [0, " << n << ")");
}

// one <DataArray> of Float64
void put_float_array(std::string& out, const std::string& name, const MatX& a) {
  out += "        <DataArray type=\"Float64\"";
  if (!name.empty()) out += " Name=\"" + xml_escape(name) + "\"";
  out += " NumberOfComponents=\"";
  put_int(out, a.cols());
  out += "\" format=\"ascii\">\n";
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    out += "          ";
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      if (j) out += ' ';
      put_double(out, a(i, j));
    }
    out += '\n';
  }
  out += "        </DataArray>\n";
}

void put_int_array(std::string& out, const char* type, const char* name,
                   const std::vector<long long>& v, int per_line) {
  out += "        <DataArray type=\"";
  out += type;
  out += "\" Name=\"";
  out += name;
  out += "\" format=\"ascii\">\n";
  for (size_t i = 0; i < v.size(); ++i) {
    out += (i % size_t(per_line) == 0) ? "          " : " ";
    put_int(out, v[i]);
    if (i % size_t(per_line) == size_t(per_line) - 1 || i + 1 == v.size()) out += '\n';
  }
  out += "        </DataArray>\n";
}

void put_fields(std::string& out, const char* tag, const std::vector<VtkField>& fields) {
  if (fields.empty()) return;
  out += "      <";
  out += tag;
  // the first scalar and first vector field are the active ones
  for (const VtkField& f : fields)
    if (f.values.cols() == 1) {
      out += " Scalars=\"" + xml_escape(f.name) + "\"";
      break;
    }
  for (const VtkField& f : fields)
    if (f.values.cols() == 3) {
      out += " Vectors=\"" + xml_escape(f.name) + "\"";
      break;
    }
  out += ">\n";
  for (const VtkField& f : fields) put_float_array(out, f.name, f.values);
  out += "      </";
  out += tag;
  out += ">\n";
}

void put_cells(std::string& out, const char* tag, const std::vector<long long>& conn,
               const std::vector<long long>& offsets) {
  out += "      <";
  out += tag;
  out += ">\n";
  put_int_array(out, "Int64", "connectivity", conn, 12);
  put_int_array(out, "Int64", "offsets", offsets, 12);
  out += "      </";
  out += tag;
  out += ">\n";
}

// the whole content goes to a temporary file next to `path`, then replaces it
void write_atomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  std::string tmp_name = ".";
  tmp_name += path.filename().string();
  tmp_name += ".tmp.";
  tmp_name += std::to_string(::getpid());
  const std::filesystem::path tmp = dir / tmp_name;
  {
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    HYPLAN_THROW_UNLESS(os.good(), path.string()
                                       << ": cannot open '" << tmp.string() << "' for writing");
    os.write(content.data(), std::streamsize(content.size()));
    os.flush();
    if (!os.good()) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      HYPLAN_THROW_UNLESS(false, path.string() << ": write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp, ec2);
    HYPLAN_THROW_UNLESS(false, path.string() << ": cannot rename temporary file: " << ec.message());
  }
}

const char* kHeaderEnd = "\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";

}  // namespace

void write_vtu(const std::filesystem::path& path, ConstRef<MatX3> points, const MatX8i& hexes,
               const std::vector<VtkField>& point_data, const std::vector<VtkField>& cell_data) {
  const std::string file = path.string();
  require_finite(points, file, "Points");
  const Eigen::Index n = points.rows(), h = hexes.rows();
  std::vector<long long> conn, offsets, types;
  conn.reserve(size_t(8 * h));
  for (Eigen::Index e = 0; e < h; ++e) {
    for (int k = 0; k < 8; ++k) {
      check_index(hexes(e, k), n, file, "hexahedron", e);
      conn.push_back(hexes(e, k));
    }
    offsets.push_back(8 * (e + 1));
    types.push_back(12);  // VTK_HEXAHEDRON
  }
  check_fields(point_data, n, file, "point data");
  check_fields(cell_data, h, file, "cell data");

  std::string out = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0";
  out += kHeaderEnd;
  out += "  <UnstructuredGrid>\n    <Piece NumberOfPoints=\"";
  put_int(out, n);
  out += "\" NumberOfCells=\"";
  put_int(out, h);
  out += "\">\n";
  put_fields(out, "PointData", point_data);
  put_fields(out, "CellData", cell_data);
  out += "      <Points>\n";
  put_float_array(out, "Points", points);
  out += "      </Points>\n      <Cells>\n";
  put_int_array(out, "Int64", "connectivity", conn, 8);
  put_int_array(out, "Int64", "offsets", offsets, 12);
  put_int_array(out, "UInt8", "types", types, 24);
  out += "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
  write_atomically(path, out);
}

void write_vtp(const std::filesystem::path& path, const VtpGeometry& g,
               const std::vector<VtkField>& point_data, const std::vector<VtkField>& cell_data) {
  const std::string file = path.string();
  require_finite(g.points, file, "Points");
  const Eigen::Index n = g.points.rows();

  std::vector<long long> vconn, voff, lconn, loff, pconn, poff;
  for (size_t i = 0; i < g.verts.size(); ++i) {
    check_index(g.verts[i], n, file, "vertex", Eigen::Index(i));
    vconn.push_back(g.verts[i]);
    voff.push_back(static_cast<long long>(i + 1));
  }
  for (size_t l = 0; l < g.lines.size(); ++l) {
    HYPLAN_THROW_UNLESS(g.lines[l].size() >= 2, file << ": polyline " << l
                                                     << ": expected ≥ 2 points, got "
                                                     << g.lines[l].size());
    for (int idx : g.lines[l]) {
      check_index(idx, n, file, "polyline", Eigen::Index(l));
      lconn.push_back(idx);
    }
    loff.push_back(static_cast<long long>(lconn.size()));
  }
  for (Eigen::Index t = 0; t < g.triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      check_index(g.triangles(t, k), n, file, "triangle", t);
      pconn.push_back(g.triangles(t, k));
    }
    poff.push_back(3 * (t + 1));
  }
  const Eigen::Index ncells = Eigen::Index(voff.size() + loff.size() + poff.size());
  check_fields(point_data, n, file, "point data");
  check_fields(cell_data, ncells, file, "cell data");

  std::string out = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0";
  out += kHeaderEnd;
  out += "  <PolyData>\n    <Piece NumberOfPoints=\"";
  put_int(out, n);
  out += "\" NumberOfVerts=\"";
  put_int(out, static_cast<long long>(voff.size()));
  out += "\" NumberOfLines=\"";
  put_int(out, static_cast<long long>(loff.size()));
  out += "\" NumberOfStrips=\"0\" NumberOfPolys=\"";
  put_int(out, static_cast<long long>(poff.size()));
  out += "\">\n";
  put_fields(out, "PointData", point_data);
  put_fields(out, "CellData", cell_data);
  out += "      <Points>\n";
  put_float_array(out, "Points", g.points);
  out += "      </Points>\n";
  if (!voff.empty()) put_cells(out, "Verts", vconn, voff);
  if (!loff.empty()) put_cells(out, "Lines", lconn, loff);
  if (!poff.empty()) put_cells(out, "Polys", pconn, poff);
  out += "    </Piece>\n  </PolyData>\n</VTKFile>\n";
  write_atomically(path, out);
}

void write_vtp(const std::filesystem::path& path, const TriangleMesh& mesh,
               const std::vector<VtkField>& point_data) {
  VtpGeometry g;
  g.points = mesh.V;
  g.triangles = mesh.F;
  write_vtp(path, g, point_data);
}

void write_pvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries) {
  const std::string file = path.string();
  std::string out =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" "
      "byte_order=\"LittleEndian\">\n  <Collection>\n";
  for (size_t i = 0; i < entries.size(); ++i) {
    const PvdEntry& e = entries[i];
    HYPLAN_THROW_UNLESS(std::isfinite(e.time), file << ": entry " << i << " ('" << e.file
                                                    << "'): expected a finite time, got "
                                                    << e.time);
    HYPLAN_THROW_UNLESS(!e.file.empty(), file << ": entry " << i << ": expected a file name");
    out += "    <DataSet timestep=\"";
    put_double(out, e.time);
    out += "\" group=\"\" part=\"";
    put_int(out, e.part);
    out += "\" file=\"" + xml_escape(e.file) + "\"/>\n";
  }
  out += "  </Collection>\n</VTKFile>\n";
  write_atomically(path, out);
}

}  // namespace hyplan
