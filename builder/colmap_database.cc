#include "builder/colmap_database.h"

#include <sqlite3.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace scm {
namespace {

// COLMAP's limit on image ids; pair ids are id1 * kMaxImageId + id2.
constexpr int64_t kMaxImageId = 2147483647;

// The exact schema COLMAP 3.8's database_creator writes.
constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, model INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB, prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, name TEXT NOT NULL UNIQUE, camera_id INTEGER NOT NULL, prior_qw REAL, prior_qx REAL, prior_qy REAL, prior_qz REAL, prior_tx REAL, prior_ty REAL, prior_tz REAL, CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647), FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);
)sql";

// A prepared statement, finalized on scope exit.
class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const ColmapDatabase& owner)
      : owner_(owner) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      const std::string msg = sqlite3_errmsg(db);
      throw std::runtime_error(owner_.path() + ": SQL error: " + msg);
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  sqlite3_stmt* get() { return stmt_; }
  void BindInt(int i, int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void BindText(int i, const std::string& s) {
    sqlite3_bind_text(stmt_, i, s.c_str(), -1, SQLITE_TRANSIENT);
  }
  void BindBlob(int i, const void* data, size_t bytes) {
    sqlite3_bind_blob64(stmt_, i, data, bytes, SQLITE_TRANSIENT);
  }
  // SQLITE_ROW or SQLITE_DONE; anything else throws.
  int Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) {
      throw std::runtime_error(owner_.path() + ": SQL error: " +
                               sqlite3_errmsg(sqlite3_db_handle(stmt_)));
    }
    return rc;
  }

 private:
  const ColmapDatabase& owner_;
  sqlite3_stmt* stmt_ = nullptr;
};

// Reads a (rows, cols, data) triple and checks the blob size before copying.
template <typename T>
std::vector<T> ReadMatrixBlob(Statement* s, int first_col, int64_t* rows,
                              int64_t* cols, const std::string& what,
                              const std::string& path) {
  *rows = sqlite3_column_int64(s->get(), first_col);
  *cols = sqlite3_column_int64(s->get(), first_col + 1);
  const void* data = sqlite3_column_blob(s->get(), first_col + 2);
  const int64_t bytes = sqlite3_column_bytes(s->get(), first_col + 2);
  if (*rows < 0 || *cols < 0 || *cols > 1024 ||
      (*cols > 0 && *rows > bytes / static_cast<int64_t>(sizeof(T)) / *cols) ||
      *rows * *cols * static_cast<int64_t>(sizeof(T)) != bytes) {
    throw std::runtime_error(
        path + ": corrupt " + what + " blob (" + std::to_string(*rows) + "x" +
        std::to_string(*cols) + " for " + std::to_string(bytes) + " bytes)");
  }
  std::vector<T> out(static_cast<size_t>(*rows * *cols));
  if (bytes > 0) std::memcpy(out.data(), data, static_cast<size_t>(bytes));
  return out;
}

FeatureMatches ToMatches(const std::vector<uint32_t>& flat) {
  FeatureMatches m(flat.size() / 2);
  for (size_t i = 0; i < m.size(); ++i) m[i] = {flat[2 * i], flat[2 * i + 1]};
  return m;
}

}  // namespace

int ColmapCameraModelNumParams(int model_id) {
  switch (model_id) {
    case 0:
      return 3;
    case 1:
      return 4;
    case 2:
      return 4;
    case 3:
      return 5;
    case 4:
      return 8;
    case 6:
      return 12;
    default:
      return -1;
  }
}

int64_t ColmapPairId(int64_t image_id1, int64_t image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return image_id1 * kMaxImageId + image_id2;
}

std::pair<int64_t, int64_t> ColmapPairFromId(int64_t pair_id) {
  const int64_t id2 = pair_id % kMaxImageId;
  return {(pair_id - id2) / kMaxImageId, id2};
}

ColmapDatabase::ColmapDatabase(const std::string& path) : path_(path) {
  if (sqlite3_open_v2(path.c_str(), &db_,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw std::runtime_error(path + ": cannot open database: " + msg);
  }
  try {
    Exec(kSchema);
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

ColmapDatabase::~ColmapDatabase() {
  if (db_) sqlite3_close(db_);
}

void ColmapDatabase::Exec(const std::string& sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    Fail("SQL error: " + msg);
  }
}

void ColmapDatabase::Fail(const std::string& what) const {
  throw std::runtime_error(path_ + ": " + what);
}

void ColmapDatabase::BeginTransaction() { Exec("BEGIN TRANSACTION;"); }
void ColmapDatabase::Commit() { Exec("COMMIT;"); }

int64_t ColmapDatabase::AddCamera(const ColmapCameraRow& camera) {
  const int n = ColmapCameraModelNumParams(camera.model);
  if (n < 0 || static_cast<int>(camera.params.size()) != n) {
    Fail("camera model " + std::to_string(camera.model) + " needs " +
         std::to_string(n) + " parameters, got " +
         std::to_string(camera.params.size()));
  }
  Statement s(db_,
              "INSERT INTO cameras(model, width, height, params, "
              "prior_focal_length) VALUES(?, ?, ?, ?, ?);",
              *this);
  s.BindInt(1, camera.model);
  s.BindInt(2, camera.width);
  s.BindInt(3, camera.height);
  s.BindBlob(4, camera.params.data(), camera.params.size() * sizeof(double));
  s.BindInt(5, camera.prior_focal_length ? 1 : 0);
  s.Step();
  return sqlite3_last_insert_rowid(db_);
}

int64_t ColmapDatabase::AddImage(const std::string& name, int64_t camera_id) {
  Statement s(db_, "INSERT INTO images(name, camera_id) VALUES(?, ?);", *this);
  s.BindText(1, name);
  s.BindInt(2, camera_id);
  s.Step();
  return sqlite3_last_insert_rowid(db_);
}

void ColmapDatabase::WriteKeypoints(int64_t image_id,
                                    const std::vector<Keypoint>& keypoints) {
  std::vector<float> data(keypoints.size() * 4);
  for (size_t i = 0; i < keypoints.size(); ++i) {
    data[4 * i + 0] = keypoints[i].x + 0.5f;
    data[4 * i + 1] = keypoints[i].y + 0.5f;
    data[4 * i + 2] = keypoints[i].scale;
    data[4 * i + 3] = keypoints[i].orientation;
  }
  Statement s(db_,
              "INSERT OR REPLACE INTO keypoints(image_id, rows, cols, data) "
              "VALUES(?, ?, 4, ?);",
              *this);
  s.BindInt(1, image_id);
  s.BindInt(2, static_cast<int64_t>(keypoints.size()));
  s.BindBlob(3, data.data(), data.size() * sizeof(float));
  s.Step();
}

void ColmapDatabase::WriteDescriptors(int64_t image_id,
                                      const DescriptorMatrix& descriptors) {
  Statement s(db_,
              "INSERT OR REPLACE INTO descriptors(image_id, rows, cols, data) "
              "VALUES(?, ?, 128, ?);",
              *this);
  s.BindInt(1, image_id);
  s.BindInt(2, descriptors.rows());
  s.BindBlob(3, descriptors.data(), static_cast<size_t>(descriptors.size()));
  s.Step();
}

void ColmapDatabase::WriteMatches(int64_t image_id1, int64_t image_id2,
                                  const FeatureMatches& matches) {
  WritePairRows(
      "INSERT OR REPLACE INTO matches(pair_id, rows, cols, data) "
      "VALUES(?, ?, 2, ?);",
      image_id1, image_id2, matches);
}

void ColmapDatabase::WriteTwoViewGeometry(int64_t image_id1, int64_t image_id2,
                                          const FeatureMatches& inliers) {
  // Config 2: COLMAP's TwoViewGeometry::CALIBRATED.
  WritePairRows(
      "INSERT OR REPLACE INTO two_view_geometries(pair_id, rows, cols, data, "
      "config) VALUES(?, ?, 2, ?, 2);",
      image_id1, image_id2, inliers);
}

void ColmapDatabase::WritePairRows(const char* sql, int64_t image_id1,
                                   int64_t image_id2,
                                   const FeatureMatches& matches) {
  if (image_id1 == image_id2) Fail("matches of an image with itself");
  // COLMAP stores matches oriented from the smaller to the larger id.
  const bool swap = image_id1 > image_id2;
  std::vector<uint32_t> data(matches.size() * 2);
  for (size_t i = 0; i < matches.size(); ++i) {
    data[2 * i] = swap ? matches[i].second : matches[i].first;
    data[2 * i + 1] = swap ? matches[i].first : matches[i].second;
  }
  Statement s(db_, sql, *this);
  s.BindInt(1, ColmapPairId(image_id1, image_id2));
  s.BindInt(2, static_cast<int64_t>(matches.size()));
  s.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
  s.Step();
}

void ColmapDatabase::ClearMatches() {
  Exec("DELETE FROM matches; DELETE FROM two_view_geometries;");
}

std::vector<ColmapCameraRow> ColmapDatabase::ReadCameras() const {
  Statement s(db_,
              "SELECT camera_id, model, width, height, params, "
              "prior_focal_length FROM cameras ORDER BY camera_id;",
              *this);
  std::vector<ColmapCameraRow> out;
  while (s.Step() == SQLITE_ROW) {
    ColmapCameraRow c;
    c.camera_id = sqlite3_column_int64(s.get(), 0);
    c.model = sqlite3_column_int(s.get(), 1);
    c.width = sqlite3_column_int(s.get(), 2);
    c.height = sqlite3_column_int(s.get(), 3);
    const int n = ColmapCameraModelNumParams(c.model);
    const int bytes = sqlite3_column_bytes(s.get(), 4);
    if (n < 0 || bytes != n * static_cast<int>(sizeof(double))) {
      Fail("camera " + std::to_string(c.camera_id) +
           " has an unknown model or a corrupt parameter blob");
    }
    c.params.resize(n);
    std::memcpy(c.params.data(), sqlite3_column_blob(s.get(), 4), bytes);
    c.prior_focal_length = sqlite3_column_int(s.get(), 5) != 0;
    out.push_back(c);
  }
  return out;
}

std::vector<ColmapImageRow> ColmapDatabase::ReadImages() const {
  Statement s(db_,
              "SELECT image_id, name, camera_id FROM images ORDER BY image_id;",
              *this);
  std::vector<ColmapImageRow> out;
  while (s.Step() == SQLITE_ROW) {
    ColmapImageRow r;
    r.image_id = sqlite3_column_int64(s.get(), 0);
    const unsigned char* name = sqlite3_column_text(s.get(), 1);
    r.name = name ? reinterpret_cast<const char*>(name) : "";
    r.camera_id = sqlite3_column_int64(s.get(), 2);
    out.push_back(r);
  }
  return out;
}

std::vector<Keypoint> ColmapDatabase::ReadKeypoints(int64_t image_id) const {
  Statement s(db_, "SELECT rows, cols, data FROM keypoints WHERE image_id = ?;",
              *this);
  s.BindInt(1, image_id);
  if (s.Step() != SQLITE_ROW) return {};
  int64_t rows = 0, cols = 0;
  const std::vector<float> data =
      ReadMatrixBlob<float>(&s, 0, &rows, &cols, "keypoints", path_);
  if (rows > 0 && cols != 2 && cols != 4 && cols != 6) {
    Fail("keypoints of image " + std::to_string(image_id) + " have " +
         std::to_string(cols) + " columns; expected 2, 4 or 6");
  }
  std::vector<Keypoint> out(static_cast<size_t>(rows));
  for (int64_t i = 0; i < rows; ++i) {
    const float* r = &data[static_cast<size_t>(i * cols)];
    Keypoint& k = out[static_cast<size_t>(i)];
    k.x = r[0] - 0.5f;
    k.y = r[1] - 0.5f;
    if (cols == 4) {
      k.scale = r[2];
      k.orientation = r[3];
    } else if (cols == 6) {
      // Affine shape [a11 a12; a21 a22]: scale from the first column,
      // orientation from its angle (as COLMAP's FeatureKeypoint does).
      k.scale = std::hypot(r[2], r[4]);
      k.orientation = std::atan2(r[4], r[2]);
    }
  }
  return out;
}

DescriptorMatrix ColmapDatabase::ReadDescriptors(int64_t image_id) const {
  Statement s(db_,
              "SELECT rows, cols, data FROM descriptors WHERE image_id = ?;",
              *this);
  s.BindInt(1, image_id);
  if (s.Step() != SQLITE_ROW) return DescriptorMatrix(0, 128);
  int64_t rows = 0, cols = 0;
  const std::vector<uint8_t> data =
      ReadMatrixBlob<uint8_t>(&s, 0, &rows, &cols, "descriptors", path_);
  if (rows > 0 && cols != 128) {
    Fail("descriptors of image " + std::to_string(image_id) + " have " +
         std::to_string(cols) + " columns; expected 128");
  }
  DescriptorMatrix out(rows, 128);
  if (rows > 0) std::memcpy(out.data(), data.data(), data.size());
  return out;
}

FeatureMatches ColmapDatabase::ReadMatches(int64_t image_id1,
                                           int64_t image_id2) const {
  Statement s(db_, "SELECT rows, cols, data FROM matches WHERE pair_id = ?;",
              *this);
  s.BindInt(1, ColmapPairId(image_id1, image_id2));
  if (s.Step() != SQLITE_ROW) return {};
  int64_t rows = 0, cols = 0;
  const std::vector<uint32_t> data =
      ReadMatrixBlob<uint32_t>(&s, 0, &rows, &cols, "matches", path_);
  if (rows > 0 && cols != 2) Fail("matches blob must have 2 columns");
  FeatureMatches m = ToMatches(data);
  if (image_id1 > image_id2) {
    for (auto& p : m) std::swap(p.first, p.second);
  }
  return m;
}

std::map<int64_t, FeatureMatches> ColmapDatabase::ReadTwoViewGeometries()
    const {
  Statement s(db_, "SELECT pair_id, rows, cols, data FROM two_view_geometries;",
              *this);
  std::map<int64_t, FeatureMatches> out;
  while (s.Step() == SQLITE_ROW) {
    const int64_t pair_id = sqlite3_column_int64(s.get(), 0);
    int64_t rows = 0, cols = 0;
    const std::vector<uint32_t> data = ReadMatrixBlob<uint32_t>(
        &s, 1, &rows, &cols, "two_view_geometries", path_);
    if (rows == 0) continue;
    if (cols != 2) Fail("two_view_geometries blob must have 2 columns");
    out[pair_id] = ToMatches(data);
  }
  return out;
}

int64_t ColmapDatabase::NumRows(const std::string& table) const {
  static const char* kTables[] = {"cameras",   "images",
                                  "keypoints", "descriptors",
                                  "matches",   "two_view_geometries"};
  bool known = false;
  for (const char* t : kTables) known = known || table == t;
  if (!known) throw std::invalid_argument("NumRows: unknown table " + table);
  Statement s(db_, "SELECT COUNT(*) FROM " + table + ";", *this);
  s.Step();
  return sqlite3_column_int64(s.get(), 0);
}

}  // namespace scm
