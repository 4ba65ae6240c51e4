#include "builder/stage_manifest.h"

#include <utility>

#include "common/file_util.h"

namespace scm {

StageManifest::StageManifest(std::string path) : path_(std::move(path)) {
  try {
    if (FileExists(path_)) json_ = nlohmann::json::parse(ReadFileBytes(path_));
  } catch (const std::exception&) {
    json_ = nlohmann::json::object();  // A damaged manifest reruns everything.
  }
  if (!json_.is_object()) json_ = nlohmann::json::object();
}

const nlohmann::json* StageManifest::Finished(
    const std::string& stage, const nlohmann::json& inputs) const {
  auto it = json_.find(stage);
  if (it == json_.end() || !it->is_object() || !it->contains("inputs") ||
      (*it)["inputs"] != inputs || !it->contains("results"))
    return nullptr;
  return &(*it)["results"];
}

const nlohmann::json* StageManifest::Results(const std::string& stage) const {
  auto it = json_.find(stage);
  if (it == json_.end() || !it->is_object() || !it->contains("results"))
    return nullptr;
  return &(*it)["results"];
}

void StageManifest::Invalidate(const std::vector<std::string>& stages) {
  for (const auto& s : stages) json_.erase(s);
  Save();
}

void StageManifest::Record(const std::string& stage,
                           const nlohmann::json& inputs,
                           const nlohmann::json& results) {
  json_[stage] = {{"inputs", inputs}, {"results", results}};
  Save();
}

void StageManifest::Save() const {
  WriteFileAtomic(path_, json_.dump(1) + "\n");
}

}  // namespace scm
