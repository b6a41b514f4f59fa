// Cycle counting, initial liquefaction and cyclic instability (measures.hpp).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "state/error.hpp"
#include "measures.hpp"

namespace qs::analysis {

namespace {
// The smallest k > q with k % 4 == want.
int next_index(int q, int want) {
  int k = q + 1;
  while (k % 4 != want) ++k;
  return k;
}
double clamp01(double f) { return std::isfinite(f) ? std::clamp(f, 0.0, 1.0) : 0.0; }
}  // namespace

void CycleCounter::push_event(CycleEvent::Kind k, double position, double gamma) {
  events_.push_back(CycleEvent{k, position, sign_ < 0 ? -gamma : gamma, 0.25 * quarter_});
}

double CycleCounter::add(double gamma_in, int dir_in) {
  const std::size_t r = rows_++;
  if (sign_ == 0 && dir_in != 0) {  // the first moving direction fixes the mirroring
    sign_ = dir_in > 0 ? 1 : -1;
    if (sign_ < 0) {
      prev_gamma_ = -prev_gamma_;
      seg_gamma_ = -seg_gamma_;  // events keep the unmirrored strain
    }
  }
  const int s = sign_ == 0 ? 1 : sign_;
  const double g = s * gamma_in;
  const int d = dir_in == 0 ? prev_dir_ : s * (dir_in > 0 ? 1 : -1);
  if (r == 0) {
    seg_gamma_ = g;
    prev_gamma_ = g;
    prev_dir_ = d;
    push_event(CycleEvent::Kind::Start, 0.0, g);
    live_ = 0.0;
    return live_;
  }
  const double pos = static_cast<double>(r);
  if (prev_dir_ != 0 && d != 0 && d != prev_dir_) {  // reversal between rows r-1 and r
    const bool positive = prev_dir_ > 0;             // was moving +x: positive amplitude
    const double extreme = positive ? std::max(prev_gamma_, g) : std::min(prev_gamma_, g);
    const double at = (extreme == g) ? pos : pos - 1.0;
    quarter_ = next_index(quarter_, positive ? 1 : 3);
    (positive ? last_pos_amp_ : last_neg_amp_) = extreme;
    seg_gamma_ = extreme;
    push_event(positive ? CycleEvent::Kind::PositiveAmplitude : CycleEvent::Kind::NegativeAmplitude, at, extreme);
    prev_gamma_ = extreme;  // a zero crossing after the reversal is measured from it
  }
  const int q = quarter_ % 4;
  if ((q == 1 && prev_gamma_ > 0.0 && g <= 0.0) || (q == 3 && prev_gamma_ < 0.0 && g >= 0.0)) {
    const double frac = prev_gamma_ / (prev_gamma_ - g);
    ++quarter_;
    seg_gamma_ = 0.0;
    push_event(CycleEvent::Kind::Zero, pos - 1.0 + frac, 0.0);
  }
  // Live value within the current segment.
  const int qs = quarter_ % 4;
  double f = 0.0;
  if (qs == 1 || qs == 3) {  // heading back to gamma = 0: the next event is known
    f = seg_gamma_ != 0.0 ? (seg_gamma_ - g) / seg_gamma_ : 0.0;
  } else {  // heading out: estimate the amplitude from the previous ones
    double target = qs == 0 ? last_pos_amp_ : last_neg_amp_;
    if (target == 0.0) target = qs == 0 ? -last_neg_amp_ : -last_pos_amp_;
    if (target == 0.0) target = qs == 0 ? first_amplitude_ : -first_amplitude_;
    f = target != seg_gamma_ ? (g - seg_gamma_) / (target - seg_gamma_) : 0.0;
  }
  live_ = 0.25 * quarter_ + 0.25 * clamp01(f);
  prev_gamma_ = g;
  prev_dir_ = d;
  return live_;
}

namespace {
const char* kind_name(CycleEvent::Kind k) {
  switch (k) {
    case CycleEvent::Kind::Start:
      return "start";
    case CycleEvent::Kind::PositiveAmplitude:
      return "pos";
    case CycleEvent::Kind::Zero:
      return "zero";
    case CycleEvent::Kind::NegativeAmplitude:
      return "neg";
  }
  return "?";
}
}  // namespace

std::map<std::string, std::string> CycleCounter::save() const {
  std::map<std::string, std::string> m;
  m["cycles.first_amplitude"] = fmt::format("{}", first_amplitude_);
  m["cycles.rows"] = fmt::format("{}", rows_);
  m["cycles.sign"] = fmt::format("{}", sign_);
  m["cycles.quarter"] = fmt::format("{}", quarter_);
  m["cycles.prev_gamma"] = fmt::format("{}", prev_gamma_);
  m["cycles.prev_dir"] = fmt::format("{}", prev_dir_);
  m["cycles.seg_gamma"] = fmt::format("{}", seg_gamma_);
  m["cycles.last_pos_amp"] = fmt::format("{}", last_pos_amp_);
  m["cycles.last_neg_amp"] = fmt::format("{}", last_neg_amp_);
  m["cycles.live"] = fmt::format("{}", live_);
  std::string ev;
  for (const auto& e : events_) ev += fmt::format("{} {} {} {};", kind_name(e.kind), e.position, e.gamma, e.mark);
  m["cycles.events"] = ev;
  return m;
}

CycleCounter CycleCounter::load(const std::map<std::string, std::string>& st) {
  auto get = [&](const char* key) -> const std::string& {
    auto it = st.find(std::string("cycles.") + key);
    if (it == st.end()) throw Error(std::string("cycle counter state: missing key 'cycles.") + key + "'");
    return it->second;
  };
  auto dbl = [&](const char* key) {
    const std::string& s = get(key);
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0')
      throw Error(std::string("cycle counter state: 'cycles.") + key + "' = '" + s + "' is not a number");
    return v;
  };
  auto integer = [&](const char* key) {
    const double v = dbl(key);
    if (v != std::floor(v)) throw Error(std::string("cycle counter state: 'cycles.") + key + "' is not an integer");
    return static_cast<long long>(v);
  };
  CycleCounter c(dbl("first_amplitude"));
  c.rows_ = static_cast<std::size_t>(integer("rows"));
  c.sign_ = static_cast<int>(integer("sign"));
  c.quarter_ = static_cast<int>(integer("quarter"));
  c.prev_gamma_ = dbl("prev_gamma");
  c.prev_dir_ = static_cast<int>(integer("prev_dir"));
  c.seg_gamma_ = dbl("seg_gamma");
  c.last_pos_amp_ = dbl("last_pos_amp");
  c.last_neg_amp_ = dbl("last_neg_amp");
  c.live_ = dbl("live");
  const std::string& ev = get("events");
  std::size_t at = 0;
  while (at < ev.size()) {
    const std::size_t end = ev.find(';', at);
    if (end == std::string::npos) throw Error("cycle counter state: 'cycles.events' is not ';'-terminated");
    char kind[16] = {};
    CycleEvent e;
    if (std::sscanf(ev.substr(at, end - at).c_str(), "%15s %lf %lf %lf", kind, &e.position, &e.gamma, &e.mark) != 4)
      throw Error("cycle counter state: malformed event '" + ev.substr(at, end - at) + "'");
    const std::string k = kind;
    if (k == "start")
      e.kind = CycleEvent::Kind::Start;
    else if (k == "pos")
      e.kind = CycleEvent::Kind::PositiveAmplitude;
    else if (k == "zero")
      e.kind = CycleEvent::Kind::Zero;
    else if (k == "neg")
      e.kind = CycleEvent::Kind::NegativeAmplitude;
    else
      throw Error("cycle counter state: unknown event kind '" + k + "'");
    c.events_.push_back(e);
    at = end + 1;
  }
  return c;
}

namespace {
void check_sizes(std::size_t a, std::size_t b, const char* what) {
  if (a != b)
    throw Error(std::string(what) + ": gamma has " + std::to_string(a) + " rows but direction has " +
                std::to_string(b));
}
}  // namespace

std::vector<CycleEvent> cycle_events(const std::vector<double>& gamma, const std::vector<std::int8_t>& direction) {
  check_sizes(gamma.size(), direction.size(), "cycle events");
  CycleCounter c;
  for (std::size_t r = 0; r < gamma.size(); ++r) c.add(gamma[r], direction[r]);
  return c.events();
}

std::vector<double> count_cycles(const std::vector<double>& gamma, const std::vector<std::int8_t>& direction) {
  check_sizes(gamma.size(), direction.size(), "cycle count");
  CycleCounter c;
  std::vector<double> live(gamma.size());
  for (std::size_t r = 0; r < gamma.size(); ++r) live[r] = c.add(gamma[r], direction[r]);
  const auto& ev = c.events();
  std::vector<double> out(gamma.size());
  std::size_t k = 0;  // last event at or before row r
  for (std::size_t r = 0; r < gamma.size(); ++r) {
    const double pos = static_cast<double>(r);
    while (k + 1 < ev.size() && ev[k + 1].position <= pos) ++k;
    if (k + 1 >= ev.size()) {
      out[r] = live[r];  // after the last event: the next one is not known
      continue;
    }
    const CycleEvent &a = ev[k], &b = ev[k + 1];
    const double f = b.gamma != a.gamma ? (gamma[r] - a.gamma) / (b.gamma - a.gamma) : 0.0;
    out[r] = a.mark + (b.mark - a.mark) * clamp01(f);
  }
  return out;
}

std::vector<CyclePeak> cycle_peaks(const std::vector<double>& gamma, const std::vector<double>& cycles) {
  if (gamma.size() != cycles.size())
    throw Error("cycle peaks: gamma has " + std::to_string(gamma.size()) + " rows but cycles has " +
                std::to_string(cycles.size()));
  std::vector<CyclePeak> peaks;
  for (std::size_t r = 0; r < gamma.size(); ++r) {
    if (!(cycles[r] >= 0.0)) continue;
    const int k = static_cast<int>(std::floor(cycles[r]));
    while (static_cast<int>(peaks.size()) <= k)
      peaks.push_back(CyclePeak{static_cast<int>(peaks.size()), -INFINITY, INFINITY});
    peaks[static_cast<std::size_t>(k)].gamma_max = std::max(peaks[static_cast<std::size_t>(k)].gamma_max, gamma[r]);
    peaks[static_cast<std::size_t>(k)].gamma_min = std::min(peaks[static_cast<std::size_t>(k)].gamma_min, gamma[r]);
  }
  // A cycle that held no row (a jump over a whole cycle) has no peaks.
  peaks.erase(
      std::remove_if(peaks.begin(), peaks.end(), [](const CyclePeak& p) { return !std::isfinite(p.gamma_max); }),
      peaks.end());
  return peaks;
}

InitialLiquefaction initial_liquefaction(const std::vector<double>& r_u, const std::vector<double>& p,
                                         const std::vector<double>& cycles, const std::vector<double>& time,
                                         const LiquefactionCriteria& c) {
  const std::size_t n = r_u.size();
  if (p.size() != n || cycles.size() != n || time.size() != n)
    throw Error("initial liquefaction: r_u, p, cycles and time must have the same number of rows (" +
                std::to_string(n) + ", " + std::to_string(p.size()) + ", " + std::to_string(cycles.size()) + ", " +
                std::to_string(time.size()) + ")");
  InitialLiquefaction out;
  for (std::size_t r = 0; r < n; ++r) {
    const bool by_ru = r_u[r] >= c.ru_threshold, by_p = p[r] < c.p_threshold;
    if (!by_ru && !by_p) continue;
    out.reached = true;
    out.row = r;
    if (r == 0) {
      out.fraction = 0.0;
      out.criterion = by_ru ? "r_u" : "p";
    } else {
      // Where each criterion is crossed between rows r-1 and r (1 if not crossed there).
      const double f_ru = by_ru && r_u[r] != r_u[r - 1] ? (c.ru_threshold - r_u[r - 1]) / (r_u[r] - r_u[r - 1]) : 1.0;
      const double f_p = by_p && p[r] != p[r - 1] ? (p[r - 1] - c.p_threshold) / (p[r - 1] - p[r]) : 1.0;
      const bool ru_first = by_ru && (!by_p || f_ru <= f_p);
      out.criterion = ru_first ? "r_u" : "p";
      out.fraction = clamp01(ru_first ? f_ru : f_p);
    }
    const std::size_t a = r == 0 ? 0 : r - 1;
    out.n_il = cycles[a] + out.fraction * (cycles[r] - cycles[a]);
    out.time = time[a] + out.fraction * (time[r] - time[a]);
    if (r == 0) {
      out.n_il = cycles[0];
      out.time = time[0];
    }
    return out;
  }
  return out;
}

Instability cyclic_instability(const std::vector<double>& tau, const std::vector<std::int8_t>& direction,
                               const std::vector<double>& cycles, double tau_amp, std::size_t liquefied_row,
                               double tolerance) {
  const std::size_t n = tau.size();
  if (direction.size() != n || cycles.size() != n)
    throw Error("cyclic instability: tau, direction and cycles must have the same number of rows");
  if (!(tau_amp > 0.0)) throw Error("cyclic instability: tau_amp must be > 0, got " + std::to_string(tau_amp));
  Instability out;
  std::size_t start = 0;
  int dir = 0;
  auto check = [&](std::size_t s, std::size_t e, int d, bool last) {  // rows s..e, loading direction d
    double peak = -INFINITY;
    for (std::size_t r = s; r <= e && r < n; ++r) peak = std::max(peak, d * tau[r]);
    if (peak < (1.0 - tolerance) * tau_amp) {
      out.found = true;
      out.kind = last ? Instability::Kind::RunEnded : Instability::Kind::StrainReversal;
      out.cycle = cycles[s];
      out.row_start = s;
      out.row_end = std::min(e, n - 1);
      out.tau_peak_ratio = peak / tau_amp;
      return true;
    }
    return false;
  };
  for (std::size_t r = 0; r < n; ++r) {
    const int d = direction[r] == 0 ? dir : (direction[r] > 0 ? 1 : -1);
    if (dir == 0) {
      dir = d;
      start = r;
      continue;
    }
    if (d != dir) {
      // The reversal row itself (first row of the new direction) may carry the peak.
      if (check(start, r, dir, false)) return out;
      dir = d;
      start = r;
    }
  }
  // The run ended inside the last half-cycle: only a loading quarter that had begun
  // counts (from the start it begins at once; after a reversal, a quarter later, at
  // the return to gamma = 0), and only if the run liquefied in that half-cycle. A run
  // stopped at a whole or half cycle, or by max_cycles a step into a quarter, is not
  // unstable.
  if (dir != 0 && liquefied_row >= start && liquefied_row < n) {  // kNotLiquefied is never < n
    const double loading_from = start == 0 ? cycles[0] : cycles[start] + 0.25;
    if (cycles[n - 1] > loading_from + 1e-9) check(start, n - 1, dir, true);
  }
  return out;
}

}  // namespace qs::analysis
