#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace scm {

// The workspace's record of the builder's finished stages (`stages.json`):
// for each stage, the inputs it ran with and what it produced. A stage is
// reused when its recorded inputs equal the inputs it would run with now
// (so every option that changes a stage's result must be among its inputs),
// and the caller reuses a stage only when every earlier one was reused too.
// A missing or damaged file records nothing (everything reruns). Each change
// is written at once, atomically, so an interrupted build keeps what it
// finished.
class StageManifest {
 public:
  explicit StageManifest(std::string path);

  // The stage's recorded results if it finished with exactly these inputs;
  // nullptr otherwise.
  const nlohmann::json* Finished(const std::string& stage,
                                 const nlohmann::json& inputs) const;
  // The stage's recorded results, whatever its inputs were (nullptr when
  // none).
  const nlohmann::json* Results(const std::string& stage) const;
  // Forgets these stages (a stage and everything after it, before it
  // reruns).
  void Invalidate(const std::vector<std::string>& stages);
  // Records a finished stage.
  void Record(const std::string& stage, const nlohmann::json& inputs,
              const nlohmann::json& results);

 private:
  void Save() const;
  std::string path_;
  nlohmann::json json_;
};

}  // namespace scm
