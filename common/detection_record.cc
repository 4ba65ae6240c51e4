#include "common/detection_record.h"

#include <stdexcept>

#include <nlohmann/json.hpp>

#include "common/file_util.h"

namespace scm {

namespace {

// The bytes of text as lower-case hexadecimal, two digits each.
std::string HexBytes(const std::string& text) {
  static const char kDigits[] = "0123456789abcdef";
  std::string out;
  for (const char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    out += kDigits[c >> 4];
    out += kDigits[c & 15];
  }
  return out;
}

std::string BytesFromHex(const std::string& hex) {
  std::string bytes;
  for (size_t k = 0; k + 1 < hex.size(); k += 2)
    bytes.push_back(
        static_cast<char>(std::stoi(hex.substr(k, 2), nullptr, 16)));
  return bytes;
}

nlohmann::json DetectionJson(const DetectionRecord& d) {
  const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
  const Eigen::Vector3d& t = d.cam_from_object.translation;
  const Eigen::Quaterniond& q = d.cam_from_object.rotation;
  // R = Rz(yaw) Ry(pitch) Rx(roll), degrees (rigid3.h).
  const Eigen::Vector3d rpy = RollPitchYawDeg(r);
  nlohmann::json det = {{"model", EscapeInvalidUtf8(d.model)},
                        {"score", d.score},
                        {"confidence", d.confidence},
                        {"confidence_features", d.confidence_features},
                        {"R",
                         {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2),
                          r(2, 0), r(2, 1), r(2, 2)}},
                        {"t", {t.x(), t.y(), t.z()}},
                        {"units", EscapeInvalidUtf8(d.units)},
                        {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}},
                        {"roll_pitch_yaw_deg", {rpy.x(), rpy.y(), rpy.z()}},
                        {"inliers", d.num_inliers},
                        {"matches", d.num_matches},
                        {"gated", d.num_gated},
                        {"reproj_px", d.mean_reproj_px},
                        {"view_angle_deg", d.mean_view_angle_deg},
                        {"alternative_rms_ratio", d.alternative_rms_ratio},
                        {"guided", d.guided},
                        {"tracked", d.tracked},
                        {"flow", d.flow},
                        {"std_rotation_deg", d.rotation_std_deg},
                        {"std_translation_ratio", d.translation_std_ratio}};
  if (d.exclusive_support) det["exclusive_support"] = *d.exclusive_support;
  if (d.surface_support) det["surface_support"] = *d.surface_support;
  if (d.depth) {
    det["depth"] = {{"points", d.depth->points},
                    {"rms_mm", d.depth->rms_mm},
                    {"reproj_px", d.depth->reproj_px},
                    {"free_space", d.depth->free_space},
                    {"surface", d.depth->surface}};
  }
  if (d.stereo) {
    det["stereo"] = {{"matches", d.stereo->matches},
                     {"inliers", d.stereo->inliers},
                     {"rms_mm", d.stereo->rms_mm},
                     {"reproj_left_px", d.stereo->reproj_left_px},
                     {"reproj_right_px", d.stereo->reproj_right_px},
                     {"refined", d.stereo->refined}};
  }
  return det;
}

// The value of an optional field when it has the expected type; the line's
// other fields are read as before such fields existed.
template <typename T>
void ReadIf(const nlohmann::json& j, const char* key, T* value) {
  if (!j.contains(key)) return;
  const nlohmann::json& v = j[key];
  if constexpr (std::is_same_v<T, bool>) {
    if (v.is_boolean()) *value = v.get<bool>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (v.is_string()) *value = v.get<std::string>();
  } else {
    if (v.is_number()) *value = v.get<T>();
  }
}

DetectionRecord ParseDetection(const nlohmann::json& d) {
  DetectionRecord det;
  det.model = d.value("model", std::string());
  det.score = d.value("score", 0.0);
  // Both optional (older lines have neither); a non-finite value is written
  // as null and read as absent.
  ReadIf(d, "confidence", &det.confidence);
  if (d.contains("confidence_features") &&
      d["confidence_features"].is_array()) {
    for (const auto& v : d["confidence_features"]) {
      if (!v.is_number()) {
        det.confidence_features.clear();
        break;
      }
      det.confidence_features.push_back(v.get<double>());
    }
  }
  det.cam_from_object = PoseFromJson(d.at("R"), d.at("t"));
  ReadIf(d, "units", &det.units);
  ReadIf(d, "inliers", &det.num_inliers);
  ReadIf(d, "matches", &det.num_matches);
  ReadIf(d, "gated", &det.num_gated);
  ReadIf(d, "reproj_px", &det.mean_reproj_px);
  ReadIf(d, "view_angle_deg", &det.mean_view_angle_deg);
  ReadIf(d, "alternative_rms_ratio", &det.alternative_rms_ratio);
  if (d.contains("exclusive_support") &&
      d["exclusive_support"].is_number_integer())
    det.exclusive_support = d["exclusive_support"].get<int>();
  if (d.contains("surface_support") && d["surface_support"].is_number())
    det.surface_support = d["surface_support"].get<double>();
  if (d.contains("depth") && d["depth"].is_object()) {
    DetectionRecord::Depth depth;
    ReadIf(d["depth"], "points", &depth.points);
    ReadIf(d["depth"], "rms_mm", &depth.rms_mm);
    ReadIf(d["depth"], "reproj_px", &depth.reproj_px);
    ReadIf(d["depth"], "free_space", &depth.free_space);
    ReadIf(d["depth"], "surface", &depth.surface);
    det.depth = depth;
  }
  if (d.contains("stereo") && d["stereo"].is_object()) {
    DetectionRecord::Stereo stereo;
    ReadIf(d["stereo"], "matches", &stereo.matches);
    ReadIf(d["stereo"], "inliers", &stereo.inliers);
    ReadIf(d["stereo"], "rms_mm", &stereo.rms_mm);
    ReadIf(d["stereo"], "reproj_left_px", &stereo.reproj_left_px);
    ReadIf(d["stereo"], "reproj_right_px", &stereo.reproj_right_px);
    ReadIf(d["stereo"], "refined", &stereo.refined);
    det.stereo = stereo;
  }
  ReadIf(d, "guided", &det.guided);
  ReadIf(d, "tracked", &det.tracked);
  ReadIf(d, "flow", &det.flow);
  ReadIf(d, "std_rotation_deg", &det.rotation_std_deg);
  ReadIf(d, "std_translation_ratio", &det.translation_std_ratio);
  return det;
}

}  // namespace

std::string WriteJsonLine(const FrameRecord& record) {
  nlohmann::json line = {{"frame", EscapeInvalidUtf8(record.frame)},
                         {"detections", nlohmann::json::array()}};
  if (!IsValidUtf8(record.frame)) line["frame_hex"] = HexBytes(record.frame);
  for (const DetectionRecord& d : record.detections)
    line["detections"].push_back(DetectionJson(d));
  if (!record.error.empty()) {
    line["error"] = EscapeInvalidUtf8(record.error);
  } else {
    line["timing_ms"] = record.timing_ms;
    line["num_features"] = record.num_features;
  }
  if (record.rss_mb) line["rss_mb"] = *record.rss_mb;
  if (record.skipped > 0) line["skipped"] = record.skipped;
  // Text is made valid UTF-8 where it is put in; the replacing handler is
  // the last guard.
  return line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

FrameRecord ParseJsonLine(const std::string& line) {
  const nlohmann::json j = nlohmann::json::parse(line);
  FrameRecord r;
  r.frame = j.at("frame").is_string()
                ? j.at("frame").get<std::string>()
                : std::to_string(j.at("frame").get<int>());
  // A name that is not UTF-8 is exact in frame_hex.
  if (j.contains("frame_hex") && j["frame_hex"].is_string())
    r.frame = BytesFromHex(j["frame_hex"].get<std::string>());
  for (const auto& d : j.at("detections"))
    r.detections.push_back(ParseDetection(d));
  ReadIf(j, "error", &r.error);
  ReadIf(j, "num_features", &r.num_features);
  if (j.contains("timing_ms") && j["timing_ms"].is_object()) {
    for (const auto& [stage, ms] : j["timing_ms"].items()) {
      if (ms.is_number()) r.timing_ms[stage] = ms.get<double>();
    }
  }
  if (j.contains("rss_mb") && j["rss_mb"].is_number())
    r.rss_mb = j["rss_mb"].get<double>();
  ReadIf(j, "skipped", &r.skipped);
  return r;
}

Rigid3d PoseFromJson(const nlohmann::json& r, const nlohmann::json& t) {
  if (r.size() != 9 || t.size() != 3)
    throw std::runtime_error("pose needs R[9] and t[3]");
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = r.at(i).get<double>();
  return Rigid3d(m, Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(),
                                    t[2].get<double>()));
}

}  // namespace scm
