#pragma once
// MURP UWB recordings (mit-acl/murp-datasets, `datasets/parsed/`): real Nooploop LinkTrack ranges
// beside motion-capture truth, to measure what our range model (one bias per robot pair plus white
// noise) leaves out. One CSV per ordered robot pair, named TRIAL_base-A_targ-B_win-W_step-S.csv,
// one row per window step; each robot carries six antennas, and for base antenna I and target
// antenna J the columns are I_J (measured), I_J_t (truth), I_J_err (measured - truth) and I_J_std
// (std of the raw samples in the window), beside t and the poses, which are checked, not kept.
#include <array>
#include <string>
#include <vector>

namespace colrio::io {

inline constexpr int kMurpAntennas = 6;  ///< per robot, numbered 1..6 in the files

struct MurpRange {
  double measured = 0.0;    ///< m: mean of the raw ranges in the window
  double truth = 0.0;       ///< m: between the two antennas, from motion capture
  double window_std = 0.0;  ///< m: std of the raw ranges in the window
};

struct MurpRow {
  double t = 0.0;  ///< s since the start of the trial
  /// ranges[i][j]: base antenna i + 1 to target antenna j + 1 (column "<i+1>_<j+1>").
  std::array<std::array<MurpRange, kMurpAntennas>, kMurpAntennas> ranges{};
};

/// One file: the ranges from one robot (base) to another (target).
struct MurpPairRecording {
  std::string path;
  int trial = 0;
  int base = 0;  ///< agent numbers: 1 acl-beta, 2 acl-alpha, 3 acl-delta
  int target = 0;
  double window_s = 0.0;  ///< moving-average window (0: raw samples)
  double step_s = 0.0;
  std::vector<MurpRow> rows;  ///< t strictly increasing
};

/// Throws std::runtime_error naming the file for a name not of the form above (or base == target),
/// a missing or repeated column, no rows; and naming the file and line for a row without the
/// header's number of fields, a value that is not a finite number (and its column), t not after
/// the previous row's, or an I_J_err more than 1e-6 from I_J - I_J_t (the file is inconsistent).
MurpPairRecording read_murp_csv(const std::string& path);

/// Every file in `dir` named like a MURP recording, sorted by name; throws std::runtime_error if
/// the directory cannot be read or has none.
std::vector<MurpPairRecording> read_murp_dir(const std::string& dir);

}  // namespace colrio::io
