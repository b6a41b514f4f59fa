#include "checkpoint/dump.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <limits>
#include <sstream>

#include "checkpoint/h5io.hpp"
#include "measures/measures.hpp"
#include "state/error.hpp"

namespace qs {

namespace fs = std::filesystem;

namespace {

constexpr std::int64_t kDumpFormat = 1;

// Writes text to path atomically (tmp + rename).
void write_text_atomic(const std::string& path, const std::string& text, const std::string& what) {
  const std::string tmp = path + ".tmp";
  try {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw Error(what + " '" + path + "': cannot create " + tmp);
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    if (std::fclose(f) != 0 || !ok) throw Error(what + " '" + path + "': cannot write " + tmp);
    h5::commit_file(tmp, path, what, false);  // a dump is rebuilt by a rerun, not worth fsyncs
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

std::vector<double> xyz(const std::array<std::vector<double>, 3>& a) {
  const std::size_t n = a[0].size();
  std::vector<double> out(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t c = 0; c < 3; ++c) out[3 * i + c] = a[c][i];
  return out;
}

std::vector<std::int64_t> iota64(std::size_t n) {
  std::vector<std::int64_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::int64_t>(i);
  return v;
}

// The box corners (8 x 3) and its 12 edges as node pairs.
void cell_outline(const Domain& d, std::vector<double>& corners, std::vector<std::int64_t>& edges) {
  corners.clear();
  for (int k = 0; k < 8; ++k) {
    corners.push_back(k & 1 ? d.hi[0] : d.lo[0]);
    corners.push_back(k & 2 ? d.hi[1] : d.lo[1]);
    corners.push_back(k & 4 ? d.hi[2] : d.lo[2]);
  }
  edges.clear();
  for (int k = 0; k < 8; ++k)
    for (int bit : {1, 2, 4})
      if (!(k & bit)) {
        edges.push_back(k);
        edges.push_back(k | bit);
      }
}

void write_frame_file(const System& s, const std::string& path, bool with_contacts, std::size_t& n_contacts) {
  const Particles& p = s.particles;
  const std::size_t n = p.size();
  h5::write_atomic(path, "dump frame", [&](const h5::Node& root) {
    root.attr("kind", std::string("quicksand dump frame"));
    root.attr("format_version", kDumpFormat);
    root.attr("step", s.step);
    root.attr("time", s.time);
    root.attr("time_units", std::string("s"));
    const h5::Node g = root.create_group("particles");
    g.write("id", p.id);
    g.write("type", std::vector<std::int64_t>(p.type.begin(), p.type.end()));
    g.write("glue", p.glue);
    for (const char* k : {"id", "type", "glue"}) g.units(k, "1");
    g.write("radius", p.radius, {n});
    g.units("radius", "m");
    const std::pair<const char*, const std::array<std::vector<double>, 3>*> vec[] = {
        {"x", &p.x}, {"v", &p.v}, {"omega", &p.omega}, {"force", &p.force}, {"torque", &p.torque}};
    const char* units[] = {"m", "m/s", "rad/s", "N", "N m"};
    for (std::size_t k = 0; k < 5; ++k) {
      g.write(vec[k].first, xyz(*vec[k].second), {n, 3});
      g.units(vec[k].first, units[k]);
    }
    g.write("vertices", iota64(n));
    g.units("vertices", "1");

    // Walls: a quadrilateral across the box in each wall's plane.
    const h5::Node w = root.create_group("walls");
    std::vector<double> corners, force, position;
    std::vector<std::string> names;
    for (const Wall& wall : s.walls) {
      const int a = wall.axis, b = (a + 1) % 3, c = (a + 2) % 3;
      const double ub[4] = {s.domain.lo[b], s.domain.hi[b], s.domain.hi[b], s.domain.lo[b]};
      const double uc[4] = {s.domain.lo[c], s.domain.lo[c], s.domain.hi[c], s.domain.hi[c]};
      for (int q = 0; q < 4; ++q) {
        double x[3];
        x[a] = wall.position;
        x[b] = ub[q];
        x[c] = uc[q];
        corners.insert(corners.end(), x, x + 3);
      }
      force.insert(force.end(), {wall.force.x, wall.force.y, wall.force.z});
      position.push_back(wall.position);
      names.push_back(wall.name);
    }
    const std::size_t nw = s.walls.size();
    w.write("corners", corners, {4 * nw, 3});
    w.units("corners", "m");
    w.write("connectivity", iota64(4 * nw));
    w.units("connectivity", "1");
    w.write("force", force, {nw, 3});
    w.units("force", "N");
    w.write("position", position, {nw});
    w.units("position", "m");
    w.write_strings("name", names);

    const h5::Node cell = root.create_group("cell");
    std::vector<double> cc;
    std::vector<std::int64_t> edges;
    cell_outline(s.domain, cc, edges);
    cell.write("corners", cc, {8, 3});
    cell.units("corners", "m");
    cell.write("edges", edges);
    cell.units("edges", "1");
    std::vector<std::int64_t> periodic;
    for (bool b : s.domain.periodic) periodic.push_back(b ? 1 : 0);
    cell.write("periodic", periodic);
    cell.units("periodic", "1");

    n_contacts = 0;
    if (!with_contacts) return;
    const analysis::ContactTable t = analysis::touching_contacts(s);
    const std::size_t m = t.size();
    std::vector<double> points, branch, fn, ft;
    for (std::size_t k = 0; k < m; ++k) {
      const std::uint32_t i = t.i[k];
      const Vec3 l = t.branch[k], a = t.normal_force[k], b = t.tangential_force[k];
      // The segment from i's centre to j's (the image of j next to i across a periodic side).
      points.insert(points.end(), {p.x[0][i], p.x[1][i], p.x[2][i], p.x[0][i] - l.x, p.x[1][i] - l.y, p.x[2][i] - l.z});
      branch.insert(branch.end(), {l.x, l.y, l.z});
      fn.insert(fn.end(), {a.x, a.y, a.z});
      ft.insert(ft.end(), {b.x, b.y, b.z});
    }
    const h5::Node c = root.create_group("contacts");
    c.attr("description", std::string("touching particle-particle contacts: branch = x_i - x_j (minimum image), "
                                      "forces on i, normal along the branch"));
    c.write("id_i", t.id_i);
    c.write("id_j", t.id_j);
    c.units("id_i", "1");
    c.units("id_j", "1");
    c.write("points", points, {2 * m, 3});
    c.units("points", "m");
    c.write("edges", iota64(2 * m));
    c.units("edges", "1");
    c.write("branch", branch, {m, 3});
    c.units("branch", "m");
    c.write("normal_force", fn, {m, 3});
    c.units("normal_force", "N");
    c.write("tangential_force", ft, {m, 3});
    c.units("tangential_force", "N");
    c.write("overlap", t.overlap, {m});
    c.units("overlap", "m");
    n_contacts = m;
  }, false);
}

std::string item(const std::string& dims, const char* type, int precision, const std::string& file,
                 const std::string& dataset) {
  return fmt::format("          <DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"{}\" Format=\"HDF\">{}:{}</DataItem>\n",
                     dims, type, precision, file, dataset);
}

std::string attribute(const char* name, const char* kind, const char* center, const std::string& dims,
                      const char* type, int precision, const std::string& file, const std::string& dataset) {
  return fmt::format("        <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"{}\">\n", name, kind, center) +
         item(dims, type, precision, file, dataset) + "        </Attribute>\n";
}

}  // namespace

std::string dump_frame_name(std::int64_t step) { return fmt::format("dump/frame_{:012d}.h5", step); }

DumpSeries::DumpSeries(std::string dir, DumpSettings settings, bool fresh, std::int64_t step)
    : dir_(std::move(dir)), settings_(settings) {
  if (settings_.every < 0) throw Error("dump every must be >= 0 steps (0 = off)");
  const fs::path folder = fs::path(dir_) / "dump";
  std::error_code ec;
  if (fresh) {
    next_ = std::numeric_limits<std::int64_t>::min();  // the first call writes
    if (!enabled()) return;
    // A new run with dumps: the frames of an earlier one in this folder would mix with ours.
    if (fs::exists(folder, ec)) fs::remove_all(folder);
    fs::remove(fs::path(dir_) / "dump.xdmf", ec);
    fs::create_directories(folder);
    return;
  }
  // A resume: the frames up to `step` stay, later ones (written after the checkpoint)
  // go, and the next frame is due where the uninterrupted run would write it.
  std::ifstream in(folder / "index.csv");
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    Frame f{};
    if (std::sscanf(line.c_str(), "%ld,%lf,%zu,%zu,%zu", &f.step, &f.time, &f.particles, &f.walls, &f.contacts) != 5)
      break;
    if (f.step > step)
      fs::remove(fs::path(dir_) / dump_frame_name(f.step), ec);
    else
      index_.push_back(f);
  }
  if (enabled()) fs::create_directories(folder);
  if (index_.empty())
    next_ = enabled() ? (step / settings_.every + 1) * settings_.every : 0;
  else
    next_ = (index_.back().step / settings_.every + 1) * settings_.every;
  if (enabled() || !index_.empty()) {
    write_index();
    write_xdmf();
  }
}

bool DumpSeries::maybe_write(const System& s) {
  if (!enabled() || s.step < next_) return false;
  write(s);
  return true;
}

void DumpSeries::write(const System& s) {
  std::size_t m = 0;
  write_frame_file(s, (fs::path(dir_) / dump_frame_name(s.step)).string(), settings_.contacts, m);
  if (!index_.empty() && index_.back().step == s.step) index_.pop_back();
  index_.push_back({s.step, s.time, s.particles.size(), s.walls.size(), m});
  if (settings_.every > 0) next_ = (s.step / settings_.every + 1) * settings_.every;
  write_index();
  write_xdmf();
}

void DumpSeries::write_index() const {
  std::string t = "step,time,particles,walls,contacts\n";
  for (const Frame& f : index_) t += fmt::format("{},{:.17g},{},{},{}\n", f.step, f.time, f.particles, f.walls, f.contacts);
  write_text_atomic((fs::path(dir_) / "dump" / "index.csv").string(), t, "dump index");
}

void DumpSeries::write_xdmf() const {
  std::string out = "<?xml version=\"1.0\" ?>\n<!-- quicksand trajectory dump: one frame per file in dump/ "
                    "(docs/checkpoint-format.md) -->\n<Xdmf Version=\"3.0\">\n  <Domain>\n"
                    "    <Grid Name=\"dump\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const Frame& f : index_) {
    const std::string file = dump_frame_name(f.step);
    const std::string n1 = std::to_string(f.particles), n3 = n1 + " 3";
    out += fmt::format("    <Grid Name=\"step_{}\" GridType=\"Collection\" CollectionType=\"Spatial\">\n", f.step);
    out += fmt::format("      <Time Value=\"{:.17g}\"/>\n", f.time);
    out += "      <Grid Name=\"particles\" GridType=\"Uniform\">\n";
    out += "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" + n1 + "\" NodesPerElement=\"1\">\n" +
           item(n1, "Int", 8, file, "/particles/vertices") + "        </Topology>\n";
    out += "        <Geometry GeometryType=\"XYZ\">\n" + item(n3, "Float", 8, file, "/particles/x") +
           "        </Geometry>\n";
    out += attribute("radius", "Scalar", "Node", n1, "Float", 8, file, "/particles/radius");
    out += attribute("velocity", "Vector", "Node", n3, "Float", 8, file, "/particles/v");
    out += attribute("angular_velocity", "Vector", "Node", n3, "Float", 8, file, "/particles/omega");
    out += attribute("force", "Vector", "Node", n3, "Float", 8, file, "/particles/force");
    out += attribute("torque", "Vector", "Node", n3, "Float", 8, file, "/particles/torque");
    out += attribute("id", "Scalar", "Node", n1, "Int", 8, file, "/particles/id");
    out += attribute("type", "Scalar", "Node", n1, "Int", 8, file, "/particles/type");
    out += attribute("glue", "Scalar", "Node", n1, "Int", 1, file, "/particles/glue");
    out += "      </Grid>\n";
    if (f.walls > 0) {
      const std::string w = std::to_string(f.walls);
      out += "      <Grid Name=\"walls\" GridType=\"Uniform\">\n";
      out += "        <Topology TopologyType=\"Quadrilateral\" NumberOfElements=\"" + w + "\">\n" +
             item(std::to_string(4 * f.walls), "Int", 8, file, "/walls/connectivity") + "        </Topology>\n";
      out += "        <Geometry GeometryType=\"XYZ\">\n" +
             item(std::to_string(4 * f.walls) + " 3", "Float", 8, file, "/walls/corners") + "        </Geometry>\n";
      out += attribute("force", "Vector", "Cell", w + " 3", "Float", 8, file, "/walls/force");
      out += "      </Grid>\n";
    }
    out += "      <Grid Name=\"cell\" GridType=\"Uniform\">\n";
    out += "        <Topology TopologyType=\"Polyline\" NumberOfElements=\"12\" NodesPerElement=\"2\">\n" +
           item("24", "Int", 8, file, "/cell/edges") + "        </Topology>\n";
    out += "        <Geometry GeometryType=\"XYZ\">\n" + item("8 3", "Float", 8, file, "/cell/corners") +
           "        </Geometry>\n      </Grid>\n";
    if (f.contacts > 0) {
      const std::string m = std::to_string(f.contacts), m3 = m + " 3";
      out += "      <Grid Name=\"contacts\" GridType=\"Uniform\">\n";
      out += "        <Topology TopologyType=\"Polyline\" NumberOfElements=\"" + m + "\" NodesPerElement=\"2\">\n" +
             item(std::to_string(2 * f.contacts), "Int", 8, file, "/contacts/edges") + "        </Topology>\n";
      out += "        <Geometry GeometryType=\"XYZ\">\n" +
             item(std::to_string(2 * f.contacts) + " 3", "Float", 8, file, "/contacts/points") +
             "        </Geometry>\n";
      out += attribute("normal_force", "Vector", "Cell", m3, "Float", 8, file, "/contacts/normal_force");
      out += attribute("tangential_force", "Vector", "Cell", m3, "Float", 8, file, "/contacts/tangential_force");
      out += attribute("overlap", "Scalar", "Cell", m, "Float", 8, file, "/contacts/overlap");
      out += attribute("id_i", "Scalar", "Cell", m, "Int", 8, file, "/contacts/id_i");
      out += attribute("id_j", "Scalar", "Cell", m, "Int", 8, file, "/contacts/id_j");
      out += "      </Grid>\n";
    }
    out += "    </Grid>\n";
  }
  out += "    </Grid>\n  </Domain>\n</Xdmf>\n";
  write_text_atomic((fs::path(dir_) / "dump.xdmf").string(), out, "dump XDMF file");
}

}  // namespace qs
