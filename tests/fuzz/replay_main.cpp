// Replays files through a libFuzzer harness without libFuzzer (plain g++ builds, CI):
//   fuzz_replay_<harness> <file-or-folder>...
// Every regular file (folders: recursively) is fed once to LLVMFuzzerTestOneInput. A harness
// finding aborts (trap / escaping exception), which fails the ctest. Prints the file count.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace fs = std::filesystem;

static void run_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  const std::vector<char> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::fprintf(stderr, "%s (%zu bytes)\n", p.c_str(), buf.size());
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(buf.data()), buf.size());
}

int main(int argc, char** argv) {
  std::size_t count = 0;
  for (int a = 1; a < argc; ++a) {
    const fs::path root(argv[a]);
    if (fs::is_directory(root)) {
      std::vector<fs::path> files;
      for (const auto& e : fs::recursive_directory_iterator(root))
        if (e.is_regular_file()) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) run_file(f), ++count;
    } else if (fs::is_regular_file(root)) {
      run_file(root), ++count;
    } else {
      std::fprintf(stderr, "no such file or folder: %s\n", argv[a]);
      return 2;
    }
  }
  std::printf("replayed %zu inputs\n", count);
  return count > 0 ? 0 : 3;
}
