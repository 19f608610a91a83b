// colrio_bench: the project's one benchmark executable. `colrio_bench SUBCOMMAND --help` for each.
#include <cstdio>
#include <cstring>
#include <string>

#include "bench_command.hpp"

namespace colrio::bench {
std::map<std::string, CommandInfo>& commands() {
  static std::map<std::string, CommandInfo> registry;
  return registry;
}
}  // namespace colrio::bench

namespace {
void usage(std::FILE* out) {
  std::fprintf(out, "usage: colrio_bench SUBCOMMAND [options]   (SUBCOMMAND --help for its options)\n\n"
                    "Each sub-command prints one JSON object on stdout; logs go to stderr.\n\n"
                    "sub-commands:\n");
  for (const auto& [name, info] : colrio::bench::commands())
    std::fprintf(out, "  %-12s %s\n", name.c_str(), info.summary.c_str());
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const auto& registry = colrio::bench::commands();
  const auto it = registry.find(argv[1]);
  if (it == registry.end()) {
    std::fprintf(stderr, "colrio_bench: unknown sub-command '%s'\n\n", argv[1]);
    usage(stderr);
    return 2;
  }
  // The sub-command sees its own name as argv[0], so CLI11 prints "colrio_bench gicp" style help.
  return it->second.run(argc - 1, argv + 1);
}
