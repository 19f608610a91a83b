// colrio_bench gicp --kdtree (see kdtree_compare.hpp). Each tree sits behind one virtual call per
// query (a few ns against queries of a microsecond or more), the same for all of them. PCL and
// nanoflann run with their defaults (leaves of 15 and 10 points; ours: 32), exact search.
#include "kdtree_compare.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include <nanoflann.hpp>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "bench_command.hpp"
#include "colrio/registration/kdtree.hpp"

namespace colrio::bench {
namespace {

using Points = std::vector<Eigen::Vector3f>;

class Searcher {
 public:
  virtual ~Searcher() = default;
  virtual void build(const Points& points) = 0;
  /// The k nearest (all k exist: k < points), nearest first, or in any order if unordered.
  virtual int knn(const Eigen::Vector3f& q, int k, int* indices, float* sq_dists) = 0;
};

class Ours final : public Searcher {
 public:
  explicit Ours(bool unordered) : unordered_(unordered) {}
  void build(const Points& points) override { tree_.build(points); }
  int knn(const Eigen::Vector3f& q, int k, int* indices, float* sq_dists) override {
    return unordered_ ? tree_.knn_unordered(q, k, indices, sq_dists) : tree_.knn(q, k, indices, sq_dists);
  }

 private:
  bool unordered_;
  registration::KdTree tree_;
};

// Converts the points once: a PCL user holds a pcl::PointCloud already, so that copy is not timed.
class Pcl final : public Searcher {
 public:
  explicit Pcl(const Points& points) : cloud_(new pcl::PointCloud<pcl::PointXYZ>) {
    for (const Eigen::Vector3f& p : points) cloud_->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  }
  void build(const Points&) override { tree_.setInputCloud(cloud_); }
  int knn(const Eigen::Vector3f& q, int k, int* indices, float* sq_dists) override {
    const int found = tree_.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), k, indices_, sq_dists_);
    std::copy_n(indices_.begin(), found, indices);
    std::copy_n(sq_dists_.begin(), found, sq_dists);
    return found;
  }

 private:
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree_{true};  // sorted results, exact (epsilon 0)
  pcl::Indices indices_;
  std::vector<float> sq_dists_;
};

struct NanoflannPoints {
  const Points* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};

class Nanoflann final : public Searcher {
 public:
  void build(const Points& points) override {
    data_.points = &points;
    index_ = std::make_unique<Index>(3, data_, nanoflann::KDTreeSingleIndexAdaptorParams(
                                                   10, nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex));
    index_->buildIndex();
  }
  int knn(const Eigen::Vector3f& q, int k, int* indices, float* sq_dists) override {
    const auto found = index_->knnSearch(q.data(), static_cast<std::size_t>(k), indices_, sq_dists);
    std::copy_n(indices_, found, indices);
    return static_cast<int>(found);
  }

 private:
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, NanoflannPoints>,
                                                    NanoflannPoints, 3, std::uint32_t>;
  NanoflannPoints data_;
  std::unique_ptr<Index> index_;
  std::uint32_t indices_[registration::KdTree::kMaxK];
};

constexpr int kKs[] = {10, 20};
constexpr int kMaxK = 20;

struct Query {
  std::string name;  // "self_k10", ...
  const Points* points;
  int k;
};

// Every query's k neighbours: indices and squared distances, k per query.
struct Neighbours {
  std::vector<int> indices;
  std::vector<float> sq_dists;
};

double time_queries(Searcher& s, const Query& q, Neighbours* record) {
  int idx[kMaxK];
  float d2[kMaxK];
  if (record) {
    record->indices.assign(q.points->size() * q.k, -1);
    record->sq_dists.assign(q.points->size() * q.k, NAN);
  }
  const auto t0 = Clock::now();
  for (std::size_t i = 0; i < q.points->size(); ++i) {
    const int found = s.knn((*q.points)[i], q.k, idx, d2);
    if (found != q.k) throw std::runtime_error("kd-tree comparison: a tree found fewer than k neighbours");
    if (record) {
      std::copy_n(idx, q.k, record->indices.begin() + i * q.k);
      std::copy_n(d2, q.k, record->sq_dists.begin() + i * q.k);
    }
  }
  return ms_since(t0);
}

std::unique_ptr<Searcher> make_searcher(const std::string& name, const Points& target) {
  if (name == "ours") return std::make_unique<Ours>(false);
  if (name == "ours_unordered") return std::make_unique<Ours>(true);
  if (name == "pcl") return std::make_unique<Pcl>(target);
  return std::make_unique<Nanoflann>();
}

// Sorted distances equal to a relative 1e-5 (float rounding of a three-term sum is ~1e-7), and
// how often the neighbour sets differ (ties, or a mismatch).
nlohmann::json agreement(const Neighbours& ours, const Neighbours& other, int k) {
  std::size_t distance_mismatches = 0, set_differences = 0;
  double max_rel = 0.0;
  const std::size_t n = ours.sq_dists.size() / static_cast<std::size_t>(k);
  std::vector<float> a(k), b(k);
  std::vector<int> ia(k), ib(k);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t o = i * k;
    std::copy_n(ours.sq_dists.begin() + o, k, a.begin());
    std::copy_n(other.sq_dists.begin() + o, k, b.begin());
    std::copy_n(ours.indices.begin() + o, k, ia.begin());
    std::copy_n(other.indices.begin() + o, k, ib.begin());
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    std::sort(ia.begin(), ia.end());
    std::sort(ib.begin(), ib.end());
    bool same = true;
    for (int j = 0; j < k; ++j) {
      const double rel = std::abs(double(a[j]) - double(b[j])) / std::max(1e-12, double(std::max(a[j], b[j])));
      max_rel = std::max(max_rel, rel);
      same = same && rel <= 1e-5;
    }
    distance_mismatches += same ? 0 : 1;
    set_differences += ia == ib ? 0 : 1;
  }
  return {{"queries", n},
          {"distance_mismatches", distance_mismatches},
          {"neighbour_set_differences", set_differences},
          {"max_relative_sq_dist_diff", max_rel}};
}

void print_table(const nlohmann::json& out, const std::vector<std::string>& trees,
                 const std::vector<Query>& queries) {
  std::fprintf(stderr, "kd-tree: %zu target points, queries: the target's own (self) and %zu source points; "
               "medians of %d runs, ms (ratio to ours)\n| tree | build |",
               out["target_points"].get<std::size_t>(), out["source_points"].get<std::size_t>(),
               out["runs"].get<int>());
  for (const Query& q : queries) std::fprintf(stderr, " %s |", q.name.c_str());
  std::fprintf(stderr, " distance mismatches |\n|---|---|");
  for (std::size_t i = 0; i < queries.size(); ++i) std::fprintf(stderr, "---|");
  std::fprintf(stderr, "---|\n");
  const nlohmann::json& ours = out["trees"]["ours"];
  for (const std::string& t : trees) {
    const nlohmann::json& row = out["trees"][t];
    std::fprintf(stderr, "| %s |", t.c_str());
    std::vector<std::string> cols{"build"};
    for (const Query& q : queries) cols.push_back(q.name);
    for (const std::string& c : cols) {
      const double v = row[c + "_ms"], r = v / ours[c + "_ms"].get<double>();
      std::fprintf(stderr, t == "ours" ? " %.2f |" : " %.2f (%.2fx) |", v, r);
    }
    if (t == "ours") {
      std::fprintf(stderr, " (reference) |\n");
      continue;
    }
    std::size_t mismatches = 0, checked = 0;
    for (const Query& q : queries) {
      mismatches += row["agreement"][q.name]["distance_mismatches"].get<std::size_t>();
      checked += row["agreement"][q.name]["queries"].get<std::size_t>();
    }
    std::fprintf(stderr, " %zu of %zu queries |\n", mismatches, checked);
  }
}

}  // namespace

std::vector<std::string> kdtree_selection(const std::string& which) {
  if (which == "ours") return {"ours", "ours_unordered"};
  if (which == "pcl" || which == "nanoflann") return {"ours", "ours_unordered", which};
  if (which == "all") return {"ours", "ours_unordered", "pcl", "nanoflann"};
  throw std::invalid_argument("--kdtree: expected ours, pcl, nanoflann or all, got '" + which + "'");
}

nlohmann::json compare_kdtrees(const Points& target, const Points& queries, const std::vector<std::string>& trees,
                               int runs) {
  if (target.size() <= static_cast<std::size_t>(kMaxK) || queries.empty())
    throw std::invalid_argument("kd-tree comparison: needs more than 20 target points and some queries");
  std::vector<Query> query_sets;
  for (const int k : kKs) query_sets.push_back({"self_k" + std::to_string(k), &target, k});
  for (const int k : kKs) query_sets.push_back({"source_k" + std::to_string(k), &queries, k});

  std::vector<std::unique_ptr<Searcher>> searchers;
  for (const std::string& t : trees) searchers.push_back(make_searcher(t, target));
  // times[tree][0] build, [1 + q] query set q.
  std::vector<std::vector<std::vector<double>>> times(trees.size(),
                                                      std::vector<std::vector<double>>(1 + query_sets.size()));
  for (int r = 0; r < runs; ++r) {
    for (std::size_t t = 0; t < trees.size(); ++t) {
      const auto t0 = Clock::now();
      searchers[t]->build(target);
      times[t][0].push_back(ms_since(t0));
      for (std::size_t q = 0; q < query_sets.size(); ++q)
        times[t][1 + q].push_back(time_queries(*searchers[t], query_sets[q], nullptr));
    }
  }

  nlohmann::json out{{"target_points", target.size()}, {"source_points", queries.size()}, {"runs", runs}};
  std::vector<Neighbours> reference(query_sets.size());
  for (std::size_t t = 0; t < trees.size(); ++t) {  // trees[0] is ours, the reference
    nlohmann::json& row = out["trees"][trees[t]];
    row["build_ms"] = median(times[t][0]);
    for (std::size_t q = 0; q < query_sets.size(); ++q) {
      row[query_sets[q].name + "_ms"] = median(times[t][1 + q]);
      Neighbours found;
      time_queries(*searchers[t], query_sets[q], &found);
      if (t == 0) {
        reference[q] = std::move(found);
        continue;
      }
      row["agreement"][query_sets[q].name] = agreement(reference[q], found, query_sets[q].k);
      row["ratio_to_ours"][query_sets[q].name] = median(times[t][1 + q]) / median(times[0][1 + q]);
    }
    if (t > 0) row["ratio_to_ours"]["build"] = median(times[t][0]) / median(times[0][0]);
  }
  print_table(out, trees, query_sets);
  return out;
}

}  // namespace colrio::bench
