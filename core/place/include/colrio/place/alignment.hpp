#pragma once
// Distance between two polar contexts and the yaw between them (Scan Context, Kim and Kim 2018,
// as used by Scan Context++): the candidate's columns are compared with the query's columns
// shifted circularly; the distance is one minus the mean cosine similarity of the column pairs
// in which both have points, minimised over the shift. The shift is first estimated from the
// sector keys (a 1D circular alignment, cheap) and then refined over the full columns within a
// few sectors of it.
#include "colrio/place/scan_context.hpp"

namespace colrio::place {

struct Alignment {
  /// 1 - mean column cosine similarity, in [0, 1] for non-negative descriptors (0 = identical up
  /// to the shift); 1 when no column has points in both.
  float distance = 1.0f;
  /// Query column (c + column_shift) mod sectors matches candidate column c, in [0, sectors).
  /// A query cloud rotated counter-clockwise by theta about z relative to the candidate's gives
  /// column_shift = theta / (2 pi / sectors).
  int column_shift = 0;
  /// Rotation about z of candidate_T_query in radians, (-pi, pi]: p_candidate ~ Rz(yaw) p_query.
  /// Equals -column_shift * 2 pi / sectors, wrapped.
  double yaw = 0.0;
};

struct AlignmentOptions {
  /// Half-width of the refinement window around the sector-key shift, as a fraction of the
  /// sectors (0.1 = +-6 of 60 sectors, the value of the Scan Context authors). A value of 0.5 or
  /// more searches every shift (exact minimum, about 10 times slower).
  float search_ratio = 0.1f;
};

/// Throws std::invalid_argument if the two shapes differ (naming both) or either is empty.
Alignment align(const ScanContext& query, const ScanContext& candidate,
                const AlignmentOptions& options = {});

/// Column cosine distance at one given shift (same convention as Alignment::column_shift).
float distance_at_shift(const ScanContext& query, const ScanContext& candidate, int column_shift);

}  // namespace colrio::place
