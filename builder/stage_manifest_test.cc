#include "builder/stage_manifest.h"

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

TEST(StageManifest, ReusesAStageOnlyWithTheSameInputs) {
  test::TempDir dir;
  const std::string path = dir.File("stages.json");
  const nlohmann::json inputs = {{"images", 36}, {"options", {0.8, 4, true}}};
  {
    StageManifest m(path);
    EXPECT_EQ(m.Finished("features", inputs), nullptr);
    m.Record("features", inputs, {{"count", 7508}});
  }
  // Read back from the file, as the next build does.
  StageManifest m(path);
  const nlohmann::json* done = m.Finished("features", inputs);
  ASSERT_NE(done, nullptr);
  EXPECT_EQ(done->at("count"), 7508);
  // Any changed input (an option's value, a new option) is a miss.
  nlohmann::json changed = inputs;
  changed["options"][0] = 0.7;
  EXPECT_EQ(m.Finished("features", changed), nullptr);
  nlohmann::json added = inputs;
  added["new_option"] = 1;
  EXPECT_EQ(m.Finished("features", added), nullptr);
  // The results stay readable whatever the inputs.
  ASSERT_NE(m.Results("features"), nullptr);
  EXPECT_EQ(m.Results("matching"), nullptr);
}

TEST(StageManifest, InvalidateForgetsAndIsWrittenAtOnce) {
  test::TempDir dir;
  const std::string path = dir.File("stages.json");
  StageManifest m(path);
  m.Record("matching", {1}, {{"pairs", 10}});
  m.Record("mapping", {2}, {{"seconds", 3.5}});
  m.Invalidate({"matching", "mapping"});
  EXPECT_EQ(m.Results("matching"), nullptr);
  StageManifest again(path);
  EXPECT_EQ(again.Results("mapping"), nullptr);
}

TEST(StageManifest, ADamagedFileRerunsEverything) {
  test::TempDir dir;
  const std::string path = dir.File("stages.json");
  for (const char* bytes :
       {"{\"features\": {\"inputs\": [1], \"resul", "[1, 2]", "null", ""}) {
    WriteFileAtomic(path, bytes);
    StageManifest m(path);
    EXPECT_EQ(m.Finished("features", {1}), nullptr) << bytes;
    m.Record("features", {1}, {{"ok", true}});  // And it can be written again.
    EXPECT_NE(StageManifest(path).Finished("features", {1}), nullptr) << bytes;
  }
}

}  // namespace
}  // namespace scm
