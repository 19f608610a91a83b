#pragma once
// Every field of a PCD file as named columns of doubles, for checking against reference clouds
// whose extra fields (channel, return_type, time_stamp, ...) read_pcd (pcd.hpp) does not keep.
// DATA ascii and binary; binary_compressed is refused by name. Points are kept as stored: nothing
// is dropped, NaN included. Every problem throws std::runtime_error starting with the file path.
#include <cstddef>
#include <string>
#include <vector>

namespace colrio::io {

struct PcdFields {
  std::string path;
  std::size_t points = 0;
  /// One per column: the field's name, or name_0, name_1, ... for a field with COUNT > 1.
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  ///< columns[k][i]: column k of point i

  bool has(const std::string& name) const;
  /// The column named `name`; throws std::runtime_error listing the columns there are.
  const std::vector<double>& column(const std::string& name) const;
};

PcdFields read_pcd_fields(const std::string& path);

}  // namespace colrio::io
