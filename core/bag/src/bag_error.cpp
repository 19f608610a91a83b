#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {
namespace {

std::string compose(const std::string& file, const std::string& what, const std::string& topic,
                    std::optional<std::uint64_t> index) {
  std::string text = file + ": ";
  if (!topic.empty()) text += "topic " + topic + ", ";
  if (index) text += "message " + std::to_string(*index) + ": ";
  return text + what;
}

}  // namespace

BagError::BagError(const std::string& file, const std::string& what, const std::string& topic,
                   std::optional<std::uint64_t> index)
    : std::runtime_error(compose(file, what, topic, index)), file_(file), topic_(topic),
      index_(index) {}

}  // namespace colrio::bag
