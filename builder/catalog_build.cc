#include "builder/catalog_build.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "common/file_util.h"
#include "common/model.h"
#include "common/strings.h"

namespace scm {

void CatalogBuildOptions::Check() const {
  if (jobs < 1 || jobs > 256)
    throw std::invalid_argument("catalog build: jobs must be in [1, 256]");
}

BuildOptions CatalogEntryBuildOptions(const BuildOptions& common,
                                      const CatalogEntry& e,
                                      const std::string& catalog_path) {
  if (e.images.empty())
    throw std::runtime_error(catalog_path + ": object '" + e.name +
                             "' has no \"images\" (its photos folder)");
  BuildOptions o = common;
  o.images_dir = e.images;
  o.masks_dir = e.masks;
  if (!e.camera.empty()) o.camera_path = e.camera;
  o.out = e.model;
  o.name = e.name;
  o.workspace.clear();  // Each object's own, next to its model.
  o.ply_path.clear();
  return o;
}

namespace {

// An existing model kept instead of built: its figures.
bool KeepExisting(const std::string& path, CatalogBuildRow* row) {
  if (!FileExists(path)) return false;
  try {
    const ObjectModel m = ReadModel(path);
    row->status = "kept";
    row->num_registered = static_cast<int>(m.cameras.size());
    row->num_images = row->num_registered;
    row->num_points = static_cast<int>(m.points.size());
    std::error_code ec;
    row->model_bytes =
        static_cast<int64_t>(std::filesystem::file_size(path, ec));
    return true;
  } catch (const std::exception&) {
    return false;  // Unreadable: built again (--force needed to replace it).
  }
}

// One object's build into its row ("built" or "failed" with the reason).
void BuildObject(const BuildOptions& options, const ProgressFn& say,
                 CatalogBuildRow* row) {
  try {
    // The manifest names the model's folder: made when missing.
    const std::filesystem::path folder =
        std::filesystem::path(options.out).parent_path();
    std::error_code ec;
    if (!folder.empty() && !std::filesystem::exists(folder, ec) &&
        !std::filesystem::create_directories(folder, ec) && ec)
      throw std::runtime_error(
          folder.string() +
          ": cannot create the model's folder: " + ec.message());
    const BuildReport r = RunBuild(options, say);
    row->status = "built";
    row->num_images = r.num_images;
    row->num_registered = r.num_registered;
    row->num_points = r.num_points;
    row->model_bytes = r.model_bytes;
  } catch (const std::exception& e) {
    row->status = "failed";
    row->error = e.what();
  }
}

// The objects `only` names (all when empty), in catalog order. Throws
// std::invalid_argument for a name not in the catalog.
std::vector<const CatalogEntry*> ObjectsToBuild(
    const Catalog& catalog, const std::vector<std::string>& only) {
  const std::set<std::string> wanted(only.begin(), only.end());
  std::set<std::string> missing = wanted;
  std::vector<const CatalogEntry*> todo;
  for (const CatalogEntry& e : catalog.objects) {
    if (!wanted.empty() && !wanted.count(e.name)) continue;
    missing.erase(e.name);
    todo.push_back(&e);
  }
  if (!missing.empty())
    throw std::invalid_argument("--only: '" + *missing.begin() +
                                "' is not an object of " + catalog.path);
  return todo;
}

}  // namespace

std::vector<CatalogBuildRow> BuildCatalog(const BuildOptions& common,
                                          const Catalog& catalog,
                                          const CatalogBuildOptions& options,
                                          const ProgressFn& say) {
  options.Check();
  const std::vector<const CatalogEntry*> todo =
      ObjectsToBuild(catalog, options.only);
  // Every entry's options first: a bad entry stops before any work.
  std::vector<BuildOptions> builds;
  for (const CatalogEntry* e : todo)
    builds.push_back(CatalogEntryBuildOptions(common, *e, catalog.path));

  std::vector<CatalogBuildRow> rows(todo.size());
  std::mutex mutex;
  std::atomic<size_t> next{0};
  std::atomic<int> finished{0};
  auto worker = [&]() {
    for (size_t k = next++; k < todo.size(); k = next++) {
      CatalogBuildRow& row = rows[k];
      row.name = todo[k]->name;
      const auto start = std::chrono::steady_clock::now();
      auto object_say = [&](const std::string& line) {
        std::lock_guard<std::mutex> lock(mutex);
        if (line.rfind("warning", 0) == 0) ++row.num_warnings;
        if (say) say("[" + row.name + "] " + line);
      };
      if (common.force || !KeepExisting(builds[k].out, &row))
        BuildObject(builds[k], object_say, &row);
      row.seconds = std::chrono::duration<double>(
                        std::chrono::steady_clock::now() - start)
                        .count();
      const int done = ++finished;
      std::lock_guard<std::mutex> lock(mutex);
      if (say)
        say(Format("object %d/%zu: %s %s%s%s (%.1f s)", done, todo.size(),
                   row.name.c_str(), row.status.c_str(),
                   row.error.empty() ? "" : ": ", row.error.c_str(),
                   row.seconds));
    }
  };
  const int threads = std::min<int>(
      options.jobs, static_cast<int>(std::max<size_t>(1, todo.size())));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  return rows;
}

std::string CatalogBuildTable(const std::vector<CatalogBuildRow>& rows) {
  std::string s =
      "| object | status | photos registered | points | model bytes | "
      "warnings | seconds |\n"
      "|---|---|---|---|---|---|---|\n";
  int built = 0, kept = 0, failed = 0;
  for (const CatalogBuildRow& r : rows) {
    built += r.status == "built";
    kept += r.status == "kept";
    failed += r.status == "failed";
    if (r.status == "failed") {
      s += Format("| %s | failed: %s | | | | %d | %.1f |\n",
                  Printable(r.name).c_str(), Printable(r.error).c_str(),
                  r.num_warnings, r.seconds);
      continue;
    }
    s += Format("| %s | %s | %d/%d | %d | %lld | %d | %.1f |\n",
                Printable(r.name).c_str(), r.status.c_str(), r.num_registered,
                r.num_images, r.num_points,
                static_cast<long long>(r.model_bytes), r.num_warnings,
                r.seconds);
  }
  s += Format("\n%d built, %d kept, %d failed\n", built, kept, failed);
  return s;
}

}  // namespace scm
