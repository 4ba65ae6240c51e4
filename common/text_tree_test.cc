#include "common/text_tree.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace scm {
namespace {

const TextNode& At(const TextNode& n, const std::string& key) {
  const TextNode* v = n.Find(key);
  if (!v) throw std::runtime_error("missing " + key);
  return *v;
}

// What OpenCV's FileStorage writes, in each format, must come back whole.
TEST(TextTree, ReadsWhatOpenCvWrites) {
  for (const char* ext : {".yaml", ".xml", ".json"}) {
    SCOPED_TRACE(ext);
    cv::FileStorage fs(ext, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    fs << "title"
       << "a \"quoted\" <text> & more";
    fs << "count" << 25;
    fs << "ratio" << 0.125;
    fs << "matrix" << cv::Mat(cv::Matx23d(1, 2.5, -3e-7, 4, 5, 6));
    fs << "list"
       << "[" << 1 << 2 << 3 << "]";
    fs << "nested"
       << "{"
       << "inner"
       << "{"
       << "x" << 7 << "}"
       << "}";
    const std::string text = fs.releaseAndGetString();
    const TextNode root = ParseTextTree(text);
    ASSERT_EQ(root.kind, TextNode::Kind::kMap);
    EXPECT_EQ(At(root, "title").scalar, "a \"quoted\" <text> & more");
    EXPECT_EQ(At(root, "count").scalar, "25");
    EXPECT_DOUBLE_EQ(std::stod(At(root, "ratio").scalar), 0.125);
    const TextNode& m = At(root, "matrix");
    EXPECT_EQ(At(m, "rows").scalar, "2");
    EXPECT_EQ(At(m, "cols").scalar, "3");
    EXPECT_EQ(At(m, "dt").scalar, "d");
    const TextNode& data = At(m, "data");
    std::vector<double> values;
    if (data.kind == TextNode::Kind::kSeq) {
      for (const auto& v : data.seq) values.push_back(std::stod(v.scalar));
    } else {
      std::istringstream in(data.scalar);
      for (double v; in >> v;) values.push_back(v);
    }
    EXPECT_EQ(values, (std::vector<double>{1, 2.5, -3e-7, 4, 5, 6}));
    const TextNode& list = At(root, "list");
    if (list.kind == TextNode::Kind::kSeq) {
      ASSERT_EQ(list.seq.size(), 3u);
      EXPECT_EQ(list.seq[2].scalar, "3");
    } else {  // XML writes a short sequence as one text
      EXPECT_EQ(list.scalar, "1 2 3");
    }
    EXPECT_EQ(At(At(At(root, "nested"), "inner"), "x").scalar, "7");
  }
}

TEST(TextTree, YamlSubset) {
  const TextNode root = ParseTextTree(
      "%YAML:1.0\n"
      "---\n"
      "# a comment\n"
      "name: 'it''s'   # trailing comment\n"
      "url: a#b\n"
      "k: !!opencv-matrix\n"
      "   rows: 1\n"
      "   data: [ 1., 2.,\n"
      "      3. ]\n"
      "items:\n"
      "  - 1\n"
      "  - x: 2\n"
      "    y: 3\n"
      "  -\n"
      "    z: 4\n"
      "same_indent:\n"
      "- a\n"
      "- b\n"
      "flow: { a: 1, b: [ 2, 3 ] }\n"
      "empty:\n");
  EXPECT_EQ(At(root, "name").scalar, "it's");
  EXPECT_EQ(At(root, "url").scalar, "a#b");
  EXPECT_EQ(At(At(root, "k"), "data").seq.size(), 3u);
  const TextNode& items = At(root, "items");
  ASSERT_EQ(items.seq.size(), 3u);
  EXPECT_EQ(At(items.seq[1], "y").scalar, "3");
  EXPECT_EQ(At(items.seq[2], "z").scalar, "4");
  EXPECT_EQ(At(root, "same_indent").seq.size(), 2u);
  EXPECT_EQ(At(At(root, "flow"), "b").seq[1].scalar, "3");
  EXPECT_EQ(At(root, "empty").scalar, "");
}

void ExpectRejected(const std::string& text, const std::string& fragment) {
  try {
    ParseTextTree(text);
    ADD_FAILURE() << "accepted: " << text.substr(0, 60);
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
        << e.what();
  }
}

TEST(TextTree, RejectsMalformedInput) {
  ExpectRejected("a: 1\na: 2\n", "duplicate key");
  ExpectRejected("a: [1, 2\n", "unterminated");
  ExpectRejected("a: 1\n   b: 2\n", "line 2");
  ExpectRejected("a:\n\tb: 1\n", "tab");
  ExpectRejected("a: \"open\n", "unterminated");
  ExpectRejected("just text\n", "expected 'key: value'");
  ExpectRejected("- 1\n- 2\n", "not a map");
  ExpectRejected("<a><b>1</a>", "closes");
  ExpectRejected("<a><b>1</b>", "not closed");
  ExpectRejected("<a x=1></a>", "quoted");
  ExpectRejected("{\"a\": [1, }", "JSON");
  ExpectRejected("a: " + std::string(100, '[') + std::string(100, ']'),
                 "deeper");
  ExpectRejected(std::string(100, '{'), "deeper");
  std::string deep_xml;
  for (int i = 0; i < 100; ++i) deep_xml += "<a>";
  ExpectRejected(deep_xml, "deeper");
  std::string deep_yaml;
  for (int i = 0; i < 100; ++i) deep_yaml += std::string(i, ' ') + "a:\n";
  ExpectRejected(deep_yaml, "deeper");
}

}  // namespace
}  // namespace scm
