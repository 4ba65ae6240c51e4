#pragma once

// A catalog: many objects, each with its model file and, for building it,
// its photos. One small JSON manifest serves the renderer (scm-synth
// catalog writes it), the builder (scm-build --catalog builds every
// object), the detector (scm-detect --catalog loads every model) and the
// evaluator. Spec in docs/usage.md ("Catalogs"):
//
//   {"catalog": 1,
//    "objects": [{"name": "mug", "id": 1, "model": "models/mug.scm",
//                 "images": "photos/mug", "masks": "photos/mug/masks",
//                 "camera": "photos/mug/camera.yaml"}, ...]}
//
// Relative paths are relative to the manifest's folder. Only "model" is
// required; "id" (a positive object id, BOP's obj_id) defaults to none.

#include <string>
#include <vector>

namespace scm {

struct CatalogEntry {
  std::string name;    // Unique in the catalog; the detections' model name.
  int id = 0;          // Object id (> 0), unique; 0: not given.
  std::string model;   // The model file.
  std::string images;  // Training photos (for scm-build); may be empty.
  std::string masks;   // Their masks folder; may be empty.
  std::string camera;  // Their calibration file; may be empty.
};

struct Catalog {
  std::string path;  // The manifest, or the folder it was read from.
  std::vector<CatalogEntry> objects;
};

// A manifest (JSON, above) or a folder, whose *.scm files (sorted by name)
// are the catalog, each named by its file stem. Paths come back resolved
// against the manifest's folder. Throws std::runtime_error naming the file
// and the problem: unreadable, not a manifest, an entry without a model,
// a name or id used twice, an id that is not positive.
Catalog ReadCatalog(const std::string& path);

// The manifest text of a catalog, its paths written relative to
// `relative_to` (the manifest's folder) where they lie under it.
std::string CatalogJson(const Catalog& catalog, const std::string& relative_to);

}  // namespace scm
