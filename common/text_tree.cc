#include "common/text_tree.h"

#include <cctype>
#include <charconv>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace scm {
namespace {

[[noreturn]] void Fail(const std::string& what) {
  throw std::runtime_error(what);
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && IsSpace(s[a])) ++a;
  while (b > a && IsSpace(s[b - 1])) --b;
  return s.substr(a, b - a);
}

// Counts nodes and checks the depth while a tree is built.
class Budget {
 public:
  void Enter(int depth) {
    if (depth > kMaxTextTreeDepth) {
      Fail("nested deeper than " + std::to_string(kMaxTextTreeDepth) +
           " levels");
    }
    if (++nodes_ > kMaxTextTreeNodes) {
      Fail("more than " + std::to_string(kMaxTextTreeNodes) + " values");
    }
  }

 private:
  size_t nodes_ = 0;
};

void AddToMap(TextNode* map, std::string key, TextNode value,
              const std::string& where) {
  for (const auto& [k, v] : map->map) {
    if (k == key) Fail("duplicate key '" + key + "'" + where);
  }
  map->map.emplace_back(std::move(key), std::move(value));
}

// ---------------------------------------------------------------- JSON

TextNode FromJson(const nlohmann::json& j, int depth, Budget* budget) {
  budget->Enter(depth);
  TextNode n;
  if (j.is_object()) {
    n.kind = TextNode::Kind::kMap;
    for (const auto& [k, v] : j.items()) {
      AddToMap(&n, k, FromJson(v, depth + 1, budget), "");
    }
  } else if (j.is_array()) {
    n.kind = TextNode::Kind::kSeq;
    for (const auto& v : j) n.seq.push_back(FromJson(v, depth + 1, budget));
  } else if (j.is_string()) {
    n.scalar = j.get<std::string>();
  } else if (j.is_boolean()) {
    n.scalar = j.get<bool>() ? "1" : "0";
  } else if (!j.is_null()) {
    n.scalar = j.dump();
  }
  return n;
}

TextNode ParseJson(const std::string& s) {
  // nlohmann's parser is iterative, but check the nesting before building
  // anything so that a deep file is refused cheaply.
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > kMaxTextTreeDepth) {
        Fail("nested deeper than " + std::to_string(kMaxTextTreeDepth) +
             " levels");
      }
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(s);
  } catch (const nlohmann::json::exception& e) {
    Fail(std::string("not valid JSON: ") + e.what());
  }
  Budget budget;
  return FromJson(j, 0, &budget);
}

// ----------------------------------------------------------------- XML

class XmlParser {
 public:
  explicit XmlParser(const std::string& s) : s_(s) {}

  TextNode ParseDocument() {
    SkipMisc();
    if (!Starts("<")) Fail(Where() + ": expected an XML element");
    std::string name;
    TextNode root = ParseElement(&name, 0);
    SkipMisc();
    if (i_ != s_.size()) Fail(Where() + ": text after the root element");
    if (root.kind == TextNode::Kind::kScalar) {
      if (!Trim(root.scalar).empty())
        Fail("the root element <" + name + "> holds no entries");
      root.kind = TextNode::Kind::kMap;
      root.scalar.clear();
    }
    return root;
  }

 private:
  bool Starts(const char* p) const {
    return s_.compare(i_, std::char_traits<char>::length(p), p) == 0;
  }
  void SkipTo(const char* end, const char* what) {
    const size_t at = s_.find(end, i_);
    if (at == std::string::npos) Fail(Where() + ": unterminated " + what);
    i_ = at + std::char_traits<char>::length(end);
  }
  void SkipSpace() {
    while (i_ < s_.size() && IsSpace(s_[i_])) ++i_;
  }
  // Declarations, processing instructions, comments and whitespace.
  void SkipMisc() {
    for (;;) {
      SkipSpace();
      if (Starts("<?")) {
        SkipTo("?>", "processing instruction");
      } else if (Starts("<!--")) {
        SkipTo("-->", "comment");
      } else if (Starts("<!")) {
        SkipTo(">", "declaration");
      } else {
        return;
      }
    }
  }
  std::string Where() const {
    int line = 1;
    for (size_t k = 0; k < i_ && k < s_.size(); ++k) line += s_[k] == '\n';
    return "line " + std::to_string(line);
  }
  std::string ParseName() {
    const size_t start = i_;
    while (i_ < s_.size() &&
           (std::isalnum(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_' ||
            s_[i_] == '-' || s_[i_] == '.' || s_[i_] == ':'))
      ++i_;
    if (i_ == start) Fail(Where() + ": expected an element or attribute name");
    return s_.substr(start, i_ - start);
  }
  void AppendText(std::string* text) {
    if (s_[i_] != '&') {
      text->push_back(s_[i_++]);
      return;
    }
    static const std::pair<const char*, char> kEntities[] = {{"&lt;", '<'},
                                                             {"&gt;", '>'},
                                                             {"&amp;", '&'},
                                                             {"&quot;", '"'},
                                                             {"&apos;", '\''}};
    for (const auto& [entity, c] : kEntities) {
      if (Starts(entity)) {
        text->push_back(c);
        i_ += std::char_traits<char>::length(entity);
        return;
      }
    }
    text->push_back(s_[i_++]);
  }

  // At '<': one element, its attributes ignored. An element with child
  // elements becomes a map (a sequence when the children are all "_", as
  // OpenCV writes sequences), one with only text a scalar.
  TextNode ParseElement(std::string* name, int depth) {
    budget_.Enter(depth);
    ++i_;  // '<'
    *name = ParseName();
    if (SkipAttributes(*name)) return TextNode();  // <name ... />
    std::string text;
    std::vector<std::pair<std::string, TextNode>> children;
    ParseContent(*name, depth, &text, &children);
    return ElementNode(*name, text, std::move(children));
  }

  // After the element's name: its attributes up to and including '>' or
  // "/>"; returns true for "/>" (an empty element).
  bool SkipAttributes(const std::string& name) {
    for (;;) {
      SkipSpace();
      if (i_ >= s_.size()) Fail(Where() + ": unterminated tag <" + name);
      if (Starts("/>")) {
        i_ += 2;
        return true;
      }
      if (s_[i_] == '>') {
        ++i_;
        return false;
      }
      ParseName();
      SkipSpace();
      if (i_ >= s_.size() || s_[i_] != '=')
        Fail(Where() + ": expected '=' in an attribute of <" + name + ">");
      ++i_;
      SkipSpace();
      if (i_ >= s_.size() || (s_[i_] != '"' && s_[i_] != '\''))
        Fail(Where() + ": expected a quoted attribute value");
      const char quote = s_[i_++];
      const size_t end = s_.find(quote, i_);
      if (end == std::string::npos)
        Fail(Where() + ": unterminated attribute value");
      i_ = end + 1;
    }
  }

  // The element's content up to and including its closing tag: text
  // (entities and CDATA resolved) and child elements, in order; comments
  // and processing instructions skipped.
  void ParseContent(const std::string& name, int depth, std::string* text,
                    std::vector<std::pair<std::string, TextNode>>* children) {
    for (;;) {
      if (i_ >= s_.size()) Fail(Where() + ": <" + name + "> is not closed");
      if (Starts("</")) {
        i_ += 2;
        const std::string closing = ParseName();
        if (closing != name) {
          Fail(Where() + ": </" + closing + "> closes <" + name + ">");
        }
        SkipSpace();
        if (i_ >= s_.size() || s_[i_] != '>')
          Fail(Where() + ": expected '>' after </" + closing);
        ++i_;
        return;
      }
      if (Starts("<!--")) {
        SkipTo("-->", "comment");
      } else if (Starts("<![CDATA[")) {
        i_ += 9;
        const size_t end = s_.find("]]>", i_);
        if (end == std::string::npos) Fail(Where() + ": unterminated CDATA");
        text->append(s_, i_, end - i_);
        i_ = end + 3;
      } else if (Starts("<?")) {
        SkipTo("?>", "processing instruction");
      } else if (s_[i_] == '<') {
        std::string child_name;
        TextNode child = ParseElement(&child_name, depth + 1);
        children->emplace_back(std::move(child_name), std::move(child));
      } else {
        AppendText(text);
      }
    }
  }

  // The node of element `name` from its content: a scalar without
  // children, a sequence when every child is "_", else a map.
  static TextNode ElementNode(
      const std::string& name, const std::string& text,
      std::vector<std::pair<std::string, TextNode>> children) {
    TextNode node;
    if (children.empty()) {
      node.scalar = Trim(text);
      // OpenCV quotes strings that need it: "a b".
      if (node.scalar.size() >= 2 && node.scalar.front() == '"' &&
          node.scalar.back() == '"') {
        node.scalar = node.scalar.substr(1, node.scalar.size() - 2);
      }
      return node;
    }
    bool all_items = true;
    for (const auto& c : children) all_items = all_items && c.first == "_";
    if (all_items) {
      node.kind = TextNode::Kind::kSeq;
      for (auto& c : children) node.seq.push_back(std::move(c.second));
    } else {
      node.kind = TextNode::Kind::kMap;
      for (auto& c : children) {
        AddToMap(&node, std::move(c.first), std::move(c.second),
                 " in <" + name + ">");
      }
    }
    return node;
  }

  const std::string& s_;
  size_t i_ = 0;
  Budget budget_;
};

// ---------------------------------------------------------------- YAML

struct YamlLine {
  int number = 0;  // 1-based, for messages
  int indent = 0;
  std::string text;  // without indentation, comment and trailing space
};

// Calls f(i) for every character of `s` outside single- or double-quoted
// strings (a backslash escapes inside double quotes); stops when f returns
// false.
template <typename F>
void ForEachUnquoted(const std::string& s, F&& f) {
  char quote = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (quote) {
      if (c == '\\' && quote == '"') {
        ++i;
      } else if (c == quote) {
        quote = 0;
      }
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (!f(i)) {
      return;
    }
  }
}

// Removes a comment: '#' at the start or after whitespace, outside quotes.
std::string StripComment(const std::string& s) {
  size_t end = s.size();
  ForEachUnquoted(s, [&](size_t i) {
    if (s[i] == '#' && (i == 0 || IsSpace(s[i - 1]))) {
      end = i;
      return false;
    }
    return true;
  });
  return s.substr(0, end);
}

std::vector<YamlLine> SplitYamlLines(const std::string& s) {
  std::vector<YamlLine> lines;
  size_t start = 0;
  int number = 0;
  while (start <= s.size()) {
    size_t end = s.find('\n', start);
    if (end == std::string::npos) end = s.size();
    ++number;
    std::string raw = s.substr(start, end - start);
    start = end + 1;
    int indent = 0;
    while (indent < static_cast<int>(raw.size()) && raw[indent] == ' ')
      ++indent;
    if (indent < static_cast<int>(raw.size()) && raw[indent] == '\t') {
      Fail("line " + std::to_string(number) +
           ": tab in the indentation (YAML indents with spaces)");
    }
    std::string text = Trim(StripComment(raw.substr(indent)));
    if (text.empty()) continue;
    if (indent == 0 && (text[0] == '%' || text == "---" || text == "..." ||
                        text.rfind("--- ", 0) == 0)) {
      if (text.rfind("--- ", 0) == 0) {
        text = Trim(text.substr(4));  // "--- !!map" and the like
        if (text.empty() || text[0] == '!') continue;
      } else {
        continue;
      }
    }
    lines.push_back({number, indent, text});
  }
  return lines;
}

// Drops a leading tag ("!!opencv-matrix", "!custom") from a value.
std::string StripTag(const std::string& s) {
  if (s.empty() || s[0] != '!') return s;
  size_t i = 0;
  while (i < s.size() && !IsSpace(s[i])) ++i;
  return Trim(s.substr(i));
}

// An unquoted or quoted scalar, whole.
std::string YamlScalar(const std::string& s, const std::string& where) {
  if (s.empty() || (s[0] != '"' && s[0] != '\'')) return s;
  const char quote = s[0];
  std::string out;
  size_t i = 1;
  for (; i < s.size(); ++i) {
    if (quote == '"' && s[i] == '\\' && i + 1 < s.size()) {
      const char e = s[++i];
      out.push_back(e == 'n' ? '\n' : e == 't' ? '\t' : e);
    } else if (quote == '\'' && s[i] == '\'' && i + 1 < s.size() &&
               s[i + 1] == '\'') {
      out.push_back('\'');
      ++i;
    } else if (s[i] == quote) {
      break;
    } else {
      out.push_back(s[i]);
    }
  }
  if (i >= s.size()) Fail(where + ": unterminated quoted string");
  if (!Trim(s.substr(i + 1)).empty())
    Fail(where + ": text after a quoted string");
  return out;
}

// Flow collections: [a, b, [c]], {k: v}.
class FlowParser {
 public:
  FlowParser(const std::string& s, std::string where, Budget* budget)
      : s_(s), where_(std::move(where)), budget_(budget) {}

  TextNode ParseAll(int depth) {
    TextNode n = Parse(depth);
    Skip();
    if (i_ != s_.size()) Fail(where_ + ": text after a closing bracket");
    return n;
  }

 private:
  void Skip() {
    while (i_ < s_.size() && IsSpace(s_[i_])) ++i_;
  }
  TextNode Parse(int depth) {
    budget_->Enter(depth);
    Skip();
    if (i_ >= s_.size()) Fail(where_ + ": unterminated [ ] or { }");
    TextNode n;
    if (s_[i_] == '[' || s_[i_] == '{') {
      const bool is_map = s_[i_] == '{';
      const char close = is_map ? '}' : ']';
      n.kind = is_map ? TextNode::Kind::kMap : TextNode::Kind::kSeq;
      ++i_;
      Skip();
      if (i_ < s_.size() && s_[i_] == close) {
        ++i_;
        return n;
      }
      for (;;) {
        if (is_map) {
          std::string key = Trim(Plain(true));
          if (i_ >= s_.size() || s_[i_] != ':')
            Fail(where_ + ": expected ':' after key '" + key + "'");
          ++i_;
          AddToMap(&n, YamlScalar(key, where_), Parse(depth + 1), "");
        } else {
          n.seq.push_back(Parse(depth + 1));
        }
        Skip();
        if (i_ >= s_.size()) Fail(where_ + ": unterminated [ ] or { }");
        if (s_[i_] == ',') {
          ++i_;
          continue;
        }
        if (s_[i_] == close) {
          ++i_;
          return n;
        }
        Fail(where_ + ": expected ',' or '" + std::string(1, close) + "'");
      }
    }
    if (s_[i_] == '"' || s_[i_] == '\'') {
      const char quote = s_[i_];
      const size_t start = i_++;
      while (i_ < s_.size() && s_[i_] != quote) {
        if (quote == '"' && s_[i_] == '\\') ++i_;
        ++i_;
      }
      if (i_ >= s_.size()) Fail(where_ + ": unterminated quoted string");
      ++i_;
      n.scalar = YamlScalar(s_.substr(start, i_ - start), where_);
      return n;
    }
    n.scalar = Trim(StripTag(Trim(Plain(false))));
    return n;
  }
  // A plain scalar up to a flow indicator (and ':' for keys).
  std::string Plain(bool key) {
    const size_t start = i_;
    while (i_ < s_.size() && s_[i_] != ',' && s_[i_] != ']' && s_[i_] != '}' &&
           s_[i_] != '[' && s_[i_] != '{' && !(key && s_[i_] == ':'))
      ++i_;
    return s_.substr(start, i_ - start);
  }

  const std::string& s_;
  std::string where_;
  Budget* budget_;
  size_t i_ = 0;
};

// Whether the brackets of a flow value balance (outside quotes); negative
// balance is an error the flow parser reports.
int BracketBalance(const std::string& s) {
  int balance = 0;
  ForEachUnquoted(s, [&](size_t i) {
    if (s[i] == '[' || s[i] == '{') ++balance;
    if (s[i] == ']' || s[i] == '}') --balance;
    return true;
  });
  return balance;
}

// Position of the ':' that ends a block-map key ("key: value", "key:"),
// outside quotes; npos when the line is not a map entry.
size_t KeyColon(const std::string& s) {
  char quote = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (i == 0 && (c == '"' || c == '\'')) {
      quote = c;
    } else if (c == ':' && (i + 1 == s.size() || s[i + 1] == ' ')) {
      return i;
    } else if (c == '[' || c == '{') {
      return std::string::npos;
    }
  }
  return std::string::npos;
}

class YamlParser {
 public:
  explicit YamlParser(std::vector<YamlLine> lines) : lines_(std::move(lines)) {}

  TextNode ParseDocument() {
    if (lines_.empty()) {
      TextNode empty;
      empty.kind = TextNode::Kind::kMap;
      return empty;
    }
    TextNode root = ParseBlock(lines_[0].indent, 0);
    if (next_ < lines_.size()) {
      Fail(Where(next_) + ": unexpected indentation or text");
    }
    return root;
  }

 private:
  std::string Where(size_t k) const {
    return "line " + std::to_string(lines_[k].number);
  }
  static bool IsSeqItem(const std::string& t) {
    return t == "-" || t.rfind("- ", 0) == 0;
  }

  // A value given after "key:" or "- " on line `k` (already split off): a
  // scalar, a flow collection (which may continue on the next lines) or,
  // when empty, the more indented block that follows.
  TextNode ParseValue(std::string text, int parent_indent, int depth,
                      bool allow_same_indent_seq) {
    const size_t here = next_ - 1;
    text = StripTag(text);
    if (text.empty()) {
      if (next_ < lines_.size()) {
        const YamlLine& n = lines_[next_];
        if (n.indent > parent_indent ||
            (allow_same_indent_seq && n.indent == parent_indent &&
             IsSeqItem(n.text))) {
          return ParseBlock(n.indent, depth);
        }
      }
      budget_.Enter(depth);
      return TextNode();
    }
    if (text[0] == '[' || text[0] == '{') {
      while (BracketBalance(text) > 0 && next_ < lines_.size()) {
        text += " " + lines_[next_++].text;
      }
      return FlowParser(text, Where(here), &budget_).ParseAll(depth);
    }
    budget_.Enter(depth);
    TextNode n;
    n.scalar = YamlScalar(text, Where(here));
    return n;
  }

  TextNode ParseBlock(int indent, int depth) {
    budget_.Enter(depth);
    TextNode node;
    if (IsSeqItem(lines_[next_].text)) {
      node.kind = TextNode::Kind::kSeq;
      while (next_ < lines_.size() && lines_[next_].indent == indent &&
             IsSeqItem(lines_[next_].text)) {
        YamlLine& line = lines_[next_];
        const std::string rest = Trim(line.text.substr(1));
        if (KeyColon(rest) != std::string::npos) {
          // "- key: value": a map whose first entry shares the dash's line.
          const int item_indent =
              indent + static_cast<int>(line.text.size() - rest.size());
          line.indent = item_indent;
          line.text = rest;
          node.seq.push_back(ParseBlock(item_indent, depth + 1));
        } else {
          ++next_;
          node.seq.push_back(ParseValue(rest, indent, depth + 1, false));
        }
      }
    } else {
      node.kind = TextNode::Kind::kMap;
      while (next_ < lines_.size() && lines_[next_].indent == indent) {
        const size_t k = next_;
        const std::string& t = lines_[k].text;
        if (IsSeqItem(t)) Fail(Where(k) + ": a list item among map entries");
        const size_t colon = KeyColon(t);
        if (colon == std::string::npos) {
          Fail(Where(k) + ": expected 'key: value'");
        }
        const std::string key = YamlScalar(Trim(t.substr(0, colon)), Where(k));
        const std::string value = Trim(t.substr(colon + 1));
        ++next_;
        AddToMap(&node, key, ParseValue(value, indent, depth + 1, true),
                 " (" + Where(k) + ")");
      }
    }
    if (next_ < lines_.size() && lines_[next_].indent > indent) {
      Fail(Where(next_) + ": unexpected indentation");
    }
    return node;
  }

  std::vector<YamlLine> lines_;
  size_t next_ = 0;
  Budget budget_;
};

}  // namespace

const TextNode* TextNode::Find(const std::string& key) const {
  if (kind != Kind::kMap) return nullptr;
  for (const auto& [k, v] : map) {
    if (k == key) return &v;
  }
  return nullptr;
}

TextNode ParseTextTree(const std::string& contents) {
  size_t i = 0;
  if (contents.compare(0, 3, "\xEF\xBB\xBF") == 0) i = 3;  // UTF-8 BOM
  while (i < contents.size() && IsSpace(contents[i])) ++i;
  const std::string body = contents.substr(i);
  if (!body.empty() && body[0] == '<') return XmlParser(body).ParseDocument();
  if (!body.empty() && body[0] == '{') return ParseJson(body);
  TextNode root = YamlParser(SplitYamlLines(body)).ParseDocument();
  if (root.kind != TextNode::Kind::kMap) {
    Fail("the file is not a map of named entries");
  }
  return root;
}

bool ParseTextNumber(const std::string& text, double* value) {
  const char* begin = text.data();
  const char* end = text.data() + text.size();
  if (begin != end && *begin == '+') ++begin;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end && begin != end;
}

}  // namespace scm
