#include "common/cli.h"

#include <algorithm>

#include <gtest/gtest.h>

namespace scm {
namespace {

enum class Colour { kRed, kGreen, kBlue };

const std::vector<std::pair<std::string, Colour>> kColours = {
    {"red", Colour::kRed}, {"green", Colour::kGreen}, {"blue", Colour::kBlue}};

// Parses `args` (after the program name) into a colour that starts green;
// the exit code CLI11 gives for an error, 0 when parsing succeeds.
int Parse(std::vector<std::string> args, Colour* colour,
          std::string* help = nullptr) {
  CLI::App app{"test"};
  *colour = Colour::kGreen;
  AddEnumOption(app, "--colour", colour, kColours, "A colour");
  if (help) *help = app.help();
  std::reverse(args.begin(), args.end());  // CLI11 takes them reversed.
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return e.get_exit_code();
  }
  return 0;
}

TEST(AddEnumOption, Nominal) {
  Colour c;
  EXPECT_EQ(Parse({"--colour", "blue"}, &c), 0);
  EXPECT_EQ(c, Colour::kBlue);
  EXPECT_EQ(Parse({"--colour", "red"}, &c), 0);
  EXPECT_EQ(c, Colour::kRed);
  EXPECT_EQ(Parse({}, &c), 0);
  EXPECT_EQ(c, Colour::kGreen);
}

TEST(AddEnumOption, OnlyTheNamesAreAccepted) {
  Colour c;
  EXPECT_NE(Parse({"--colour", "purple"}, &c), 0);
  EXPECT_NE(Parse({"--colour", "0"}, &c), 0);  // Not the numbers.
  EXPECT_NE(Parse({"--colour", "Red"}, &c), 0);
}

TEST(AddEnumOption, HelpListsTheNamesAndTheDefault) {
  Colour c;
  std::string help;
  Parse({}, &c, &help);
  EXPECT_NE(help.find("--colour TEXT:{red,green,blue}=green"),
            std::string::npos)
      << help;
}

}  // namespace
}  // namespace scm
