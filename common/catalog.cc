#include "common/catalog.h"

#include <algorithm>
#include <filesystem>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "common/file_util.h"

namespace scm {
namespace {

namespace fs = std::filesystem;

// The folder's *.scm files, sorted, each named by its stem.
Catalog CatalogOfFolder(const std::string& folder) {
  Catalog catalog;
  catalog.path = folder;
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  if (ec)
    throw std::runtime_error(folder + ": cannot list folder: " + ec.message());
  for (const fs::directory_entry& entry : it) {
    if (!entry.is_regular_file(ec) || entry.path().extension() != ".scm")
      continue;
    CatalogEntry e;
    e.name = entry.path().stem().string();
    e.model = entry.path().string();
    catalog.objects.push_back(e);
  }
  std::sort(catalog.objects.begin(), catalog.objects.end(),
            [](const CatalogEntry& a, const CatalogEntry& b) {
              return a.model < b.model;
            });
  if (catalog.objects.empty())
    throw std::runtime_error(folder + ": no model files (*.scm) in the folder");
  return catalog;
}

// A path of the manifest, resolved against its folder.
std::string Resolved(const fs::path& base, const std::string& p) {
  if (p.empty()) return p;
  const fs::path path(p);
  return path.is_absolute() ? p : (base / path).lexically_normal().string();
}

std::string OptionalString(const nlohmann::json& entry, const char* key) {
  if (!entry.contains(key)) return {};
  if (!entry[key].is_string())
    throw std::runtime_error(std::string("\"") + key + "\" is not a string");
  return entry[key].get<std::string>();
}

CatalogEntry ParseEntry(const nlohmann::json& j, const fs::path& base) {
  if (!j.is_object()) throw std::runtime_error("not an object");
  CatalogEntry e;
  e.model = Resolved(base, OptionalString(j, "model"));
  if (e.model.empty()) throw std::runtime_error("no \"model\"");
  e.name = OptionalString(j, "name");
  if (e.name.empty()) e.name = fs::path(e.model).stem().string();
  if (j.contains("id")) {
    if (!j["id"].is_number_integer() || j["id"].get<long long>() <= 0 ||
        j["id"].get<long long>() > 1000000000)
      throw std::runtime_error("\"id\" is not a positive integer");
    e.id = j["id"].get<int>();
  }
  e.images = Resolved(base, OptionalString(j, "images"));
  e.masks = Resolved(base, OptionalString(j, "masks"));
  e.camera = Resolved(base, OptionalString(j, "camera"));
  return e;
}

// A path written relative to `base` when it lies under it.
std::string Relative(const std::string& p, const fs::path& base) {
  if (p.empty()) return p;
  const fs::path rel = fs::path(p).lexically_relative(base);
  if (rel.empty() || *rel.begin() == "..") return p;
  return rel.string();
}

}  // namespace

Catalog ReadCatalog(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return CatalogOfFolder(path);
  const std::string text = ReadFileBytes(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw std::runtime_error(path +
                             ": not a catalog manifest (JSON): " + e.what());
  }
  if (!j.is_object() || !j.contains("objects") || !j["objects"].is_array())
    throw std::runtime_error(path +
                             ": not a catalog manifest (no \"objects\" list)");
  if (j.contains("catalog") &&
      (!j["catalog"].is_number_integer() || j["catalog"].get<int>() != 1))
    throw std::runtime_error(path +
                             ": catalog manifest version is not 1 (this "
                             "program reads version 1)");
  Catalog catalog;
  catalog.path = path;
  const fs::path base = fs::path(path).parent_path();
  std::set<std::string> names;
  std::set<int> ids;
  for (size_t k = 0; k < j["objects"].size(); ++k) {
    CatalogEntry e;
    try {
      e = ParseEntry(j["objects"][k], base);
    } catch (const std::exception& err) {
      throw std::runtime_error(path + ": object " + std::to_string(k + 1) +
                               ": " + err.what());
    }
    if (!names.insert(e.name).second)
      throw std::runtime_error(path + ": the name '" + e.name +
                               "' is used twice");
    if (e.id > 0 && !ids.insert(e.id).second)
      throw std::runtime_error(path + ": the id " + std::to_string(e.id) +
                               " is used twice");
    catalog.objects.push_back(e);
  }
  if (catalog.objects.empty())
    throw std::runtime_error(path + ": the catalog has no objects");
  return catalog;
}

std::string CatalogJson(const Catalog& catalog,
                        const std::string& relative_to) {
  const fs::path base = fs::path(relative_to).lexically_normal();
  nlohmann::json objects = nlohmann::json::array();
  for (const CatalogEntry& e : catalog.objects) {
    nlohmann::json o = {{"name", e.name}, {"model", Relative(e.model, base)}};
    if (e.id > 0) o["id"] = e.id;
    if (!e.images.empty()) o["images"] = Relative(e.images, base);
    if (!e.masks.empty()) o["masks"] = Relative(e.masks, base);
    if (!e.camera.empty()) o["camera"] = Relative(e.camera, base);
    objects.push_back(o);
  }
  return nlohmann::json{{"catalog", 1}, {"objects", objects}}.dump(1) + "\n";
}

}  // namespace scm
