// Writes a FUSER model file with random (untrained) weights, for tests and benchmarks.
//   fuser_random_weights --config tiny|small|large --out W.safetensors [--seed S] [--f16]
//                        [--role prior|surrogate]
#include <iostream>

#include "pcl_fuser/core/cli_args.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/random_weights.hpp"

int main(int argc, char** argv) {
  return pcl_fuser::cli::run_cli("fuser_random_weights", [&] {
    pcl_fuser::cli::ArgParser args("fuser_random_weights", "write random FUSER weights");
    args.option("config", "NAME", "tiny, small or large", "", true)
        .option("out", "FILE", "output model file (.safetensors)", "", true)
        .option("seed", "S", "random seed", "0")
        .option("role", "ROLE", "prior or surrogate", "prior")
        .flag("f16", "store the tensors as F16 (default F32)");
    args.parse(argc, argv);
    using namespace pcl_fuser::engine;
    const ModelConfig config = ModelConfig::preset(args.get("config"));
    const long long seed = args.get_int("seed");
    if (seed < 0) throw pcl_fuser::InvalidInput("--seed must be non-negative");
    const std::string role = args.get("role");
    check_role(role, "--role");
    const ModelFile model = random_model(config, static_cast<std::uint64_t>(seed), role);
    write_model_file(model, args.get("out"), args.has("f16"));
    std::cout << "fuser_random_weights: " << config.name << " (" << config.num_parameters()
              << " parameters, " << role << ") -> " << args.get("out") << "\n";
    return 0;
  });
}
