#pragma once

// scm-build --catalog: every object of a catalog manifest built in one
// command, each independently (its own workspace, resumable, a failure
// stops only that object), several at a time.

#include <string>
#include <vector>

#include "builder/build.h"
#include "common/catalog.h"

namespace scm {

struct CatalogBuildOptions {
  int jobs = 1;  // Objects built at a time (>= 1).
  // Build only these objects of the catalog (names), e.g. one task of a
  // job array; empty: all.
  std::vector<std::string> only;
  void Check() const;
};

// One object's outcome, a row of the summary table.
struct CatalogBuildRow {
  std::string name;
  std::string status;  // "built", "kept" (its model already existed), or
                       // "failed".
  std::string error;   // Failed: why.
  int num_images = 0;
  int num_registered = 0;
  int num_points = 0;
  int64_t model_bytes = 0;
  int num_warnings = 0;
  double seconds = 0;
};

// The options of entry `e`'s build: `common` (every option the command line
// gave) with the entry's photos, masks, calibration, model and name.
// Throws std::runtime_error naming the catalog when the entry has no
// "images".
BuildOptions CatalogEntryBuildOptions(const BuildOptions& common,
                                      const CatalogEntry& e,
                                      const std::string& catalog_path);

// Builds the catalog's objects (`options.only`, or all) `options.jobs` at a
// time. An object whose model file exists and reads is kept without
// `common.force`; a failed build leaves no model and the others go on.
// Progress lines (each prefixed with the object's name) go to `say`, which
// is called from one thread at a time. Rows come back in catalog order.
// Throws std::invalid_argument for an `only` name not in the catalog.
std::vector<CatalogBuildRow> BuildCatalog(const BuildOptions& common,
                                          const Catalog& catalog,
                                          const CatalogBuildOptions& options,
                                          const ProgressFn& say);

// The summary table (markdown) of BuildCatalog's rows.
std::string CatalogBuildTable(const std::vector<CatalogBuildRow>& rows);

}  // namespace scm
