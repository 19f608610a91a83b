#include "colrio/place/alignment.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace colrio::place {
namespace {

constexpr double kPi = 3.14159265358979323846264338327950288;

void check_comparable(const ScanContext& a, const ScanContext& b) {
  if (a.empty() || b.empty()) throw std::invalid_argument("place::align: empty descriptor");
  if (a.rings() != b.rings() || a.sectors() != b.sectors())
    throw std::invalid_argument("place::align: descriptor shapes differ (" + std::to_string(a.rings()) + "x" +
                                std::to_string(a.sectors()) + " vs " + std::to_string(b.rings()) + "x" +
                                std::to_string(b.sectors()) + ")");
}

int wrap_shift(int shift, int sectors) {
  shift %= sectors;
  return shift < 0 ? shift + sectors : shift;
}

// Shift minimising the squared difference of the sector keys (circular 1D alignment).
int sector_key_shift(const ScanContext& query, const ScanContext& candidate) {
  const int n = query.sectors();
  const std::vector<float>& q = query.sector_key();
  const std::vector<float>& c = candidate.sector_key();
  int best = 0;
  double best_error = std::numeric_limits<double>::infinity();
  for (int shift = 0; shift < n; ++shift) {
    double error = 0.0;
    for (int j = 0; j < n; ++j) {
      const int qj = j + shift < n ? j + shift : j + shift - n;
      const double d = q[qj] - c[j];
      error += d * d;
    }
    if (error < best_error) {
      best_error = error;
      best = shift;
    }
  }
  return best;
}

}  // namespace

float distance_at_shift(const ScanContext& query, const ScanContext& candidate, int column_shift) {
  check_comparable(query, candidate);
  const int rings = query.rings(), sectors = query.sectors();
  const int shift = wrap_shift(column_shift, sectors);
  const std::vector<float>& qn = query.column_norms();
  const std::vector<float>& cn = candidate.column_norms();
  // Column dot products accumulated row by row (rows are contiguous), query column c + shift
  // against candidate column c; the wrap splits each row into two contiguous runs.
  thread_local std::vector<double> dots;
  dots.assign(sectors, 0.0);
  for (int r = 0; r < rings; ++r) {
    const float* q = query.values().data() + static_cast<std::size_t>(r) * sectors;
    const float* c = candidate.values().data() + static_cast<std::size_t>(r) * sectors;
    const int split = sectors - shift;  // candidate columns [0, split) meet query columns [shift, sectors)
    for (int j = 0; j < split; ++j) dots[j] += double{q[j + shift]} * c[j];
    for (int j = split; j < sectors; ++j) dots[j] += double{q[j - split]} * c[j];
  }
  double similarity = 0.0;
  int columns = 0;
  for (int j = 0; j < sectors; ++j) {
    const int qj = j + shift < sectors ? j + shift : j + shift - sectors;
    if (qn[qj] == 0.0f || cn[j] == 0.0f) continue;
    similarity += dots[j] / (double{qn[qj]} * cn[j]);
    ++columns;
  }
  return columns == 0 ? 1.0f : static_cast<float>(1.0 - similarity / columns);
}

Alignment align(const ScanContext& query, const ScanContext& candidate, const AlignmentOptions& options) {
  check_comparable(query, candidate);
  if (!std::isfinite(options.search_ratio) || options.search_ratio < 0.0f)
    throw std::invalid_argument("place::align: search_ratio must be a non-negative number");
  const int sectors = query.sectors();
  const int radius = static_cast<int>(std::lround(options.search_ratio * sectors));
  const bool exhaustive = 2 * radius + 1 >= sectors;
  const int centre = exhaustive ? 0 : sector_key_shift(query, candidate);
  const int first = exhaustive ? 0 : centre - radius;
  const int last = exhaustive ? sectors - 1 : centre + radius;
  Alignment best;
  best.distance = std::numeric_limits<float>::infinity();
  for (int s = first; s <= last; ++s) {
    const int shift = wrap_shift(s, sectors);
    const float d = distance_at_shift(query, candidate, shift);
    if (d < best.distance) {
      best.distance = d;
      best.column_shift = shift;
    }
  }
  // -shift sectors, wrapped to (-pi, pi] in integers so that half a turn is exactly +pi.
  const int turn = 2 * best.column_shift >= sectors ? sectors - best.column_shift : -best.column_shift;
  best.yaw = turn * (2.0 * kPi / sectors);
  return best;
}

}  // namespace colrio::place
