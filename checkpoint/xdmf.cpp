#include "checkpoint/xdmf.hpp"

#include <cstdio>
#include <filesystem>

#include "checkpoint/h5io.hpp"
#include "state/error.hpp"

namespace qs {

namespace {

// XDMF 3 description of the particles for ParaView: one Polyvertex grid whose
// geometry and attributes are the checkpoint's own datasets (read through the HDF5
// library, so the user block, chunking, Fletcher32 and deflate are transparent).
std::string xdmf_text(const System& sys, const std::string& h5_name) {
  const std::size_t n = sys.particles.size();
  std::string out;
  auto item = [&](const std::string& dims, const char* type, int precision, const std::string& dataset) {
    char buf[512];
    std::snprintf(
        buf, sizeof buf,
        "        <DataItem Dimensions=\"%s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">%s:%s</DataItem>\n",
        dims.c_str(), type, precision, h5_name.c_str(), dataset.c_str());
    return std::string(buf);
  };
  const std::string n1 = std::to_string(n), n3 = n1 + " 3";
  auto attribute = [&](const char* name, const char* kind, const std::string& dims, const char* type, int precision,
                       const std::string& dataset) {
    return std::string("      <Attribute Name=\"") + name + "\" AttributeType=\"" + kind + "\" Center=\"Node\">\n" +
           item(dims, type, precision, dataset) + "      </Attribute>\n";
  };
  char time[64];
  std::snprintf(time, sizeof time, "%.17g", sys.time);
  out += "<?xml version=\"1.0\" ?>\n";
  out += "<!-- quicksand checkpoint particles; data in " + h5_name + " (docs/checkpoint-format.md) -->\n";
  out += "<Xdmf Version=\"3.0\">\n  <Domain>\n";
  out += "    <Grid Name=\"particles\" GridType=\"Uniform\">\n";
  out += std::string("      <Time Value=\"") + time + "\"/>\n";
  out += "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" + n1 + "\" NodesPerElement=\"1\">\n" +
         item(n1, "UInt", 4, "/view/vertices") + "      </Topology>\n";
  out += "      <Geometry GeometryType=\"XYZ\">\n" + item(n3, "Float", 8, "/particles/x") + "      </Geometry>\n";
  out += attribute("radius", "Scalar", n1, "Float", 8, "/particles/radius");
  out += attribute("velocity", "Vector", n3, "Float", 8, "/particles/v");
  out += attribute("angular_velocity", "Vector", n3, "Float", 8, "/particles/omega");
  out += attribute("force", "Vector", n3, "Float", 8, "/particles/force");
  out += attribute("mass", "Scalar", n1, "Float", 8, "/particles/mass");
  out += attribute("id", "Scalar", n1, "Int", 8, "/particles/id");
  out += attribute("type", "Scalar", n1, "Int", 4, "/particles/type");
  // "Int" with precision 1 (not "Char"): ParaView then reads it as a number.
  out += attribute("glue", "Scalar", n1, "Int", 1, "/particles/glue");
  out += "    </Grid>\n  </Domain>\n</Xdmf>\n";
  return out;
}

}  // namespace

void write_xdmf(const System& sys, const std::string& h5_path) {
  const std::string path = xdmf_path(h5_path), tmp = path + ".tmp";
  const std::string text = xdmf_text(sys, std::filesystem::path(h5_path).filename().string());
  try {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw Error("XDMF file '" + path + "': cannot create " + tmp);
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    if (std::fclose(f) != 0 || !ok) throw Error("XDMF file '" + path + "': cannot write " + tmp);
    h5::commit_file(tmp, path, "XDMF file");
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

std::string xdmf_path(const std::string& h5_path) {
  const std::filesystem::path p(h5_path);
  if (p.extension() == ".h5") return std::filesystem::path(p).replace_extension(".xdmf").string();
  return h5_path + ".xdmf";
}

}  // namespace qs
