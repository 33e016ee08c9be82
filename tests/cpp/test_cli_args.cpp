// Shared CLI parsing and the exit-code mapping of run_cli.
#include <gtest/gtest.h>

#include "pcl_fuser/core/cli_args.hpp"
#include "pcl_fuser/core/error.hpp"

using namespace pcl_fuser;
using cli::ArgParser;

namespace {
ArgParser make() {
  ArgParser p("fuser_test", "Test tool.");
  p.option("method", "NAME", "method", "fuser")
      .option("out", "FILE", "output")
      .option("threads", "N", "threads", "0")
      .option("voxel", "M", "voxel size")
      .flag("quiet", "no output")
      .positionals("INPUT", "inputs", 1);
  return p;
}

std::string invalid_message(ArgParser& p, const std::vector<std::string>& args) {
  try {
    p.parse(args);
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CliArgs, ParsesAllForms) {
  ArgParser p = make();
  p.parse({"a.ply", "--method", "fuser-df", "--out=x.txt", "--quiet", "--voxel", "0.05", "b.ply", "-3"});
  EXPECT_EQ(p.get("method"), "fuser-df");
  EXPECT_EQ(p.get("out"), "x.txt");
  EXPECT_TRUE(p.has("quiet"));
  EXPECT_DOUBLE_EQ(p.get_double("voxel"), 0.05);
  EXPECT_EQ(p.get_int("threads"), 0);  // default
  EXPECT_FALSE(p.has("threads"));
  EXPECT_EQ(p.positional(), (std::vector<std::string>{"a.ply", "b.ply", "-3"}));
  EXPECT_EQ(p.get_or("out", "y"), "x.txt");
  EXPECT_DOUBLE_EQ(p.get_double_or("voxel", 1.0), 0.05);
}

TEST(CliArgs, DoubleDashEndsOptions) {
  ArgParser p = make();
  p.parse({"--", "--quiet", "-"});
  EXPECT_FALSE(p.has("quiet"));
  EXPECT_EQ(p.positional(), (std::vector<std::string>{"--quiet", "-"}));
}

TEST(CliArgs, RepeatedOptionsKeepAllValues) {
  ArgParser p = make();
  p.parse({"--out", "a", "--out", "b", "x"});
  EXPECT_EQ(p.get("out"), "b");
  EXPECT_EQ(p.get_all("out"), (std::vector<std::string>{"a", "b"}));
}

TEST(CliArgs, ClearErrors) {
  ArgParser p = make();
  EXPECT_NE(invalid_message(p, {"--nope", "x"}).find("unknown option --nope"), std::string::npos);
  EXPECT_NE(invalid_message(p, {"-q", "x"}).find("unknown option '-q'"), std::string::npos);
  EXPECT_NE(invalid_message(p, {"x", "--out"}).find("--out needs a value"), std::string::npos);
  EXPECT_NE(invalid_message(p, {"x", "--out", "--quiet"}).find("--out needs a value"), std::string::npos);
  EXPECT_NE(invalid_message(p, {"x", "--quiet=1"}).find("takes no value"), std::string::npos);
  EXPECT_NE(invalid_message(p, {}).find("missing INPUT"), std::string::npos);
  p.parse({"x", "--threads", "four", "--voxel", "1e-2cm"});
  EXPECT_THROW(p.get_int("threads"), InvalidInput);
  EXPECT_THROW(p.get_double("voxel"), InvalidInput);
  try {
    p.get_int("threads");
  } catch (const InvalidInput& e) {
    EXPECT_STREQ(e.what(), "--threads: 'four' is not an integer");
  }
  p.parse({"x"});
  EXPECT_THROW(p.get("out"), InvalidInput);  // no value, no default
  ArgParser req("t");
  req.option("data", "DIR", "data", "", true).positionals("", "", 0, 0);
  EXPECT_NE(invalid_message(req, {}).find("missing required option --data"), std::string::npos);
  EXPECT_NE(invalid_message(req, {"--data", "d", "extra"}).find("unexpected argument 'extra'"), std::string::npos);
}

TEST(CliArgs, HelpAndRunCli) {
  ArgParser p = make();
  EXPECT_THROW(p.parse({"--help"}), cli::HelpRequested);
  const std::string u = p.usage();
  EXPECT_NE(u.find("usage: fuser_test"), std::string::npos);
  EXPECT_NE(u.find("--method NAME"), std::string::npos);
  EXPECT_NE(u.find("(default fuser)"), std::string::npos);

  testing::internal::CaptureStderr();
  EXPECT_EQ(cli::run_cli("fuser_x", [] { return 0; }), 0);
  EXPECT_EQ(cli::run_cli("fuser_x", []() -> int { throw InvalidInput("bad thing"); }), 2);
  EXPECT_EQ(cli::run_cli("fuser_x", []() -> int { throw FileError("f.ply", "truncated"); }), 2);
  EXPECT_EQ(cli::run_cli("fuser_x", []() -> int { throw std::runtime_error("boom"); }), 1);
  EXPECT_EQ(cli::run_cli("fuser_x", []() -> int { throw 42; }), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("fuser_x: error: bad thing\n"), std::string::npos) << err;
  EXPECT_NE(err.find("fuser_x: error: f.ply: truncated\n"), std::string::npos) << err;
  EXPECT_NE(err.find("fuser_x: error: boom\n"), std::string::npos) << err;
  testing::internal::CaptureStdout();
  EXPECT_EQ(cli::run_cli("fuser_x", [&]() -> int { p.parse({"-h"}); return 5; }), 0);
  EXPECT_NE(testing::internal::GetCapturedStdout().find("usage:"), std::string::npos);
}
