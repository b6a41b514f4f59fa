#include "shear.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sstream>

#include "checkpoint/results.hpp"
#include "measures/measures.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"
#include "measure.hpp"
#include "sample.hpp"

namespace qs::protocols {

namespace fs = std::filesystem;

double between_layers_height(const System& s) {
  const auto& P = s.particles;
  double wsum[2] = {0, 0}, zsum[2] = {0, 0};
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    if (!s.pairs.touching[k]) continue;
    const auto i = s.pairs.i[k], j = s.pairs.j[k];
    const bool gi = P.glue[i] != kFree, gj = P.glue[j] != kFree;
    if (gi == gj) continue;
    const auto g = gi ? i : j;
    if (P.glue[g] != 0 && P.glue[g] != 1) continue;  // frozen, not a layer
    const int layer = P.glue[g];
    // Force on the free particle: pairs.force acts on i.
    const double fz_free = gi ? -s.pairs.force[2][k] : s.pairs.force[2][k];
    const double w = layer == 0 ? fz_free : -fz_free;  // compressive: up from below, down from above
    wsum[layer] += w;
    zsum[layer] += w * P.x[2][g];
  }
  for (int l = 0; l < 2; ++l)
    if (!(wsum[l] > 0.0))
      throw Error(
          fmt::format("the glued layer at the {} wall exerts no compressive force on the free particles: "
                      "not a prepared sample under stress",
                      l == 0 ? "lower" : "upper"));
  return zsum[1] / wsum[1] - zsum[0] / wsum[0];
}

Shear::Shear(const CaseConfig& c) : c_(c) {
  const auto& sh = c_.shear;
  if (sh.record_interval % sh.control_interval != 0)
    throw Error(fmt::format("shear.record_interval ({}) must be a multiple of shear.control_interval ({})",
                            sh.record_interval, sh.control_interval));
}

void Shear::begin(System& s, double nominal_p0) {
  const auto& sh = c_.shear;
  const int lo = find_wall(s, 2, false), hi = find_wall(s, 2, true);
  if (lo != 0 || hi != 1 || s.walls.size() != 2 || !s.domain.periodic[0] || !s.domain.periodic[1])
    throw Error(
        "cyclic shear needs a prepared sample: periodic x and y, a lower and an upper z wall "
        "(the state of preparation stage 3 or later)");
  for (auto& w : s.walls) w.velocity = Vec3{};
  double dmax = 0;
  for (double r : s.particles.radius) dmax = std::max(dmax, 2 * r);
  const double th = sh.glue_thickness * dmax;
  std::size_t glued[2] = {0, 0};
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    for (int w = 0; w < 2; ++w)
      if (s.particles.glue[i] == kFree && s.walls[static_cast<std::size_t>(w)].distance(s.particles.x[2][i]) < th) {
        s.particles.glue[i] = static_cast<std::int8_t>(w);
        ++glued[w];
      }
  }
  if (glued[0] == 0 || glued[1] == 0)
    throw Error(fmt::format("shear.glue_thickness = {} x d_max glues no particle to the {} wall", sh.glue_thickness,
                            glued[0] == 0 ? "lower" : "upper"));
  if (glued[0] + glued[1] >= s.particles.size())
    throw Error(fmt::format("shear.glue_thickness = {} x d_max glues every particle", sh.glue_thickness));
  if (sh.density_scale != 1.0) set_density_scale(s, c_.material, sh.density_scale);
  if (sh.dt > 0) s.settings.dt = sh.dt;
  // A given skin is kept fixed; 0 (the default) makes it adaptive, whatever the
  // sample was prepared with.
  s.settings.skin_auto = !(sh.skin > 0);
  if (sh.skin > 0) s.settings.skin = sh.skin;
  s.setup();
  h_ = specimen_length(s, 2);
  volume_ = analysis::specimen_volume(s);
  if (sh.stress_volume == "between_layers") volume_ *= between_layers_height(s) / h_;
  const Mat3 sig = s.contact_stress(volume_);
  const double p_meas = (sig[0][0] + sig[1][1] + sig[2][2]) / 3.0;
  p_start_ = p_meas;
  p0_ = sh.p0_source == "nominal" ? nominal_p0 : p_meas;
  if (!(p0_ > 0))
    throw Error(fmt::format("the sample carries no mean stress (p = {} Pa): not a prepared sample", p_meas));
  tau_amp_ = sh.csr * p0_;
  dir_ = 1;
  s.walls[1].velocity[0] = sh.gamma_dot * h_;
  start_ = s.step;
  x_wall_ = prev_gamma_ = 0;
  quarters_ = limit_reversals_ = 0;
  liq_step_ = -1;
  rows_.clear();
  stop_reason_.clear();
}

ShearRow Shear::measure(const System& s) const {
  ShearRow r;
  r.step = s.step;
  r.time = s.time;
  r.gamma = x_wall_ / h_;
  const Mat3 sig = s.contact_stress(volume_ > 0.0 ? volume_ : analysis::specimen_volume(s));
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r.sigma[static_cast<std::size_t>(3 * a + b)] = sig[a][b];
  const analysis::StressSummary st = analysis::stress_summary(sig);
  r.p = st.p;
  r.q = st.q;
  r.tau = st.tau;
  r.r_u = analysis::pore_pressure_ratio(r.p, p0_);
  r.direction = dir_;
  r.quarters = quarters_;
  return r;
}

void Shear::write_checkpoint_files(const System& s, const RunControl& rc, const std::string& file,
                                   const std::string& stage) const {
  write_rows(rc, s.settings.dt);
  write_protocol_checkpoint(s, rc, file, stage, c_.text, save_state());
}

bool Shear::run(System& s, const RunControl& rc) {
  const auto& sh = c_.shear;
  fs::create_directories(rc.directory);
  Cadence cad(rc, s.step);
  while (stop_reason_.empty()) {
    if (const int sig = stop_requested()) {
      write_checkpoint_files(s, rc, "checkpoint.h5", "shear_running");
      throw Interrupted(fmt::format("stopped by signal {} at step {}; {}/checkpoint.h5 written (`quicksand resume {}` "
                                    "continues)",
                                    sig, s.step, rc.directory, rc.directory),
                        sig);
    }
    if (cad.checkpoint_due(s.step)) write_checkpoint_files(s, rc, "checkpoint.h5", "shear_running");
    const std::int64_t rel = s.step - start_;
    ShearRow r = measure(s);
    bool event = false;
    if ((prev_gamma_ > 0 && r.gamma <= 0) || (prev_gamma_ < 0 && r.gamma >= 0)) {
      ++quarters_;
      event = true;
    }
    prev_gamma_ = r.gamma;
    const bool at_amp = dir_ > 0 ? r.tau >= tau_amp_ : r.tau <= -tau_amp_;
    const bool at_limit = dir_ > 0 ? r.gamma >= sh.strain_limit : r.gamma <= -sh.strain_limit;
    if (at_amp || at_limit) {
      dir_ = -dir_;
      ++quarters_;
      if (!at_amp) ++limit_reversals_;
      event = true;
    }
    if (liq_step_ < 0 && (r.r_u >= sh.ru_threshold || r.p < sh.p_threshold)) {
      liq_step_ = s.step;
      liq_quarters_ = quarters_;
      event = true;
    }
    r.direction = dir_;
    r.quarters = quarters_;
    if (rel % sh.record_interval == 0 || event) {
      r.coordination = analysis::coordination(s).z_m;
      rows_.push_back(r);
    }
    if (static_cast<double>(quarters_) >= 4.0 * sh.max_cycles)
      stop_reason_ = fmt::format("max_cycles = {} reached", sh.max_cycles);
    else if (liq_step_ >= 0 && static_cast<double>(quarters_ - liq_quarters_) >= 4.0 * sh.cycles_after_liquefaction)
      stop_reason_ = fmt::format("{} cycles after initial liquefaction", sh.cycles_after_liquefaction);
    else if (rel >= sh.max_steps)
      stop_reason_ = fmt::format("max_steps = {} reached", sh.max_steps);
    if (cad.progress_due()) {
      Progress pr;
      pr.stage = fmt::format("shear CSR {}", sh.csr);
      pr.step = s.step;
      pr.time = s.time;
      pr.stress = {r.p, r.tau, r.gamma};
      pr.extra = r.r_u;
      pr.note = fmt::format("cycle {:.2f} of at most {:g} ({} quarters){}", 0.25 * static_cast<double>(quarters_),
                            sh.max_cycles, quarters_,
                            liq_step_ >= 0 ? fmt::format(" | liquefied at step {}", liq_step_) : "");
      pr.steps_per_second = cad.steps_per_second(s.step);
      pr.fraction = sh.max_cycles > 0 ? static_cast<double>(quarters_) / (4.0 * sh.max_cycles) : -1.0;
      pr.eta_basis = fmt::format("max_cycles = {:g}", sh.max_cycles);
      rc.progress(pr);
    }
    if (rc.after_control) rc.after_control(s);
    if (rc.stop_after && rc.stop_after(s.step)) return false;
    if (!stop_reason_.empty()) break;
    const double v = dir_ * sh.gamma_dot * h_;
    s.walls[1].velocity[0] = v;
    s.run(sh.control_interval);
    x_wall_ += v * (s.settings.dt * static_cast<double>(sh.control_interval));
  }
  s.walls[1].velocity[0] = 0.0;
  write_checkpoint_files(s, rc, "shear_end.h5", "shear_end");
  write_checkpoint_files(s, rc, "checkpoint.h5", "shear_end");
  return true;
}

template <class Self, class F>
void Shear::state_fields(Self& self, F&& f) {
  f("shear.p0", self.p0_);
  f("shear.tau_amp", self.tau_amp_);
  f("shear.h", self.h_);
  f("shear.x_wall", self.x_wall_);
  f("shear.prev_gamma", self.prev_gamma_);
  f("shear.dir", self.dir_);
  f("shear.start", self.start_);
  f("shear.quarters", self.quarters_);
  f("shear.liq_step", self.liq_step_);
  f("shear.liq_quarters", self.liq_quarters_);
  f("shear.limit_reversals", self.limit_reversals_);
  f("shear.stop_reason", self.stop_reason_);
}

StateMap Shear::save_state() const {
  StateMap m;
  put(m, "command", std::string("shear"));
  put(m, "status", std::string(stop_reason_.empty() ? "running" : "done"));
  put(m, "shear.csr", c_.shear.csr);
  put(m, "shear.cycles_after_liquefaction", c_.shear.cycles_after_liquefaction);
  put(m, "shear.volume", volume_);
  put(m, "shear.rows", static_cast<std::int64_t>(rows_.size()));
  state_fields(*this, [&](const char* key, const auto& v) { put(m, key, v); });
  return m;
}

void Shear::load_state(const StateMap& m) {
  if (get_string(m, "command") != "shear")
    throw Error("not a shear checkpoint (command '" + get_string(m, "command") + "')");
  state_fields(*this, [&](const char* key, auto& v) { get(m, key, v); });
  // Checkpoints written before the stress volume was stored used the wall gap.
  volume_ = m.count("shear.volume") ? get_double(m, "shear.volume") : 0.0;
}

namespace {
constexpr const char* kHeader =
    "step,time,gamma,tau,p,q,r_u,s_xx,s_xy,s_xz,s_yx,s_yy,s_yz,s_zx,s_zy,s_zz,direction,quarters,z_m";
}

analysis::ShearSeries Shear::series(const RunControl& rc, double dt) const {
  analysis::ShearSeries out;
  out.sample = c_.name;
  out.engine_version = rc.engine_version;
  out.sample_hash = rc.parent_hash;
  out.case_text = c_.text;
  out.dt = dt;
  out.p0 = p0_;
  out.tau_amp = tau_amp_;
  out.gamma_dot = c_.shear.gamma_dot;
  out.height = h_;
  out.stress_volume = volume_;
  std::vector<double> gamma;
  std::vector<std::int8_t> dir;
  for (const auto& r : rows_) {
    gamma.push_back(r.gamma);
    dir.push_back(static_cast<std::int8_t>(r.direction));
  }
  const std::vector<double> cycles = analysis::count_cycles(gamma, dir);
  for (std::size_t k = 0; k < rows_.size(); ++k) {
    const auto& r = rows_[k];
    Mat3 sig;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) sig[a][b] = r.sigma[static_cast<std::size_t>(3 * a + b)];
    out.append_row(r.step, r.time, r.gamma, sig, r.direction, cycles[k], r.coordination);
    out.quarters.push_back(r.quarters);
  }
  return out;
}

void Shear::write_rows(const RunControl& rc, double dt) const {
  const std::string& dir = rc.directory;
  const analysis::ShearSeries ser = series(rc, dt);
  const fs::path path = fs::path(dir) / "series.csv", tmp = fs::path(dir) / "series.csv.tmp";
  {
    std::ofstream o(tmp);
    o << kHeader << ",cycle\n";
    char buf[64];
    auto num = [&](double v) {
      std::snprintf(buf, sizeof buf, ",%.17g", v);
      o << buf;
    };
    for (std::size_t k = 0; k < rows_.size(); ++k) {
      const auto& r = rows_[k];
      o << r.step;
      for (double v : {r.time, r.gamma, r.tau, r.p, r.q, r.r_u}) num(v);
      for (double v : r.sigma) num(v);
      o << "," << r.direction << "," << r.quarters;
      num(r.coordination);
      num(ser.cycle[k]);
      o << "\n";
    }
    o.flush();
    if (!o) throw Error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
  analysis::write_series((fs::path(dir) / "series.h5").string(), ser);
}

void Shear::load_rows(const std::string& dir, std::int64_t step) {
  const fs::path path = fs::path(dir) / "series.csv";
  std::ifstream in(path);
  if (!in) throw Error("cannot open " + path.string() + " (the shear series beside the checkpoint)");
  std::string line;
  std::getline(in, line);
  // Series written before the cycle column have 19 columns.
  const std::size_t columns = line == kHeader ? 19 : line == std::string(kHeader) + ",cycle" ? 20 : 0;
  if (columns == 0) throw Error(path.string() + ": not a quicksand shear series (header differs)");
  rows_.clear();
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    std::vector<double> f;
    const char* c = line.c_str();
    while (*c) {
      char* end = nullptr;
      f.push_back(std::strtod(c, &end));  // also reads "nan" (z_m without contacts)
      if (end == c || (*end != ',' && *end != '\0'))
        throw Error(fmt::format("{}:{}: malformed row", path.string(), lineno));
      c = *end ? end + 1 : end;
    }
    if (f.size() != columns)
      throw Error(fmt::format("{}:{}: expected {} columns, got {}", path.string(), lineno, columns, f.size()));
    ShearRow r;
    r.step = static_cast<std::int64_t>(f[0]);
    r.time = f[1];
    r.gamma = f[2];
    r.tau = f[3];
    r.p = f[4];
    r.q = f[5];
    r.r_u = f[6];
    for (std::size_t k = 0; k < 9; ++k) r.sigma[k] = f[7 + k];
    r.direction = static_cast<int>(f[16]);
    r.quarters = static_cast<std::int64_t>(f[17]);
    r.coordination = f[18];
    if (r.step < step) rows_.push_back(r);  // the row at `step` is measured again
  }
}

}  // namespace qs::protocols
