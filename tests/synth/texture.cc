#include "tests/synth/texture.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace scm::synth {
namespace {

using Rng = std::mt19937;

int RandInt(Rng& rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(rng);
}
double RandReal(Rng& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}
cv::Scalar RandColor(Rng& rng, int lo = 0, int hi = 255) {
  return cv::Scalar(RandInt(rng, lo, hi), RandInt(rng, lo, hi),
                    RandInt(rng, lo, hi));
}

// A smooth random colour field: coarse random colours upsampled.
cv::Mat ColorField(Rng& rng, int width, int height, int cells, int lo, int hi) {
  cv::Mat coarse(cells, cells, CV_8UC3);
  for (int y = 0; y < cells; ++y)
    for (int x = 0; x < cells; ++x)
      coarse.at<cv::Vec3b>(y, x) = cv::Vec3b(
          RandInt(rng, lo, hi), RandInt(rng, lo, hi), RandInt(rng, lo, hi));
  cv::Mat out;
  cv::resize(coarse, out, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  return out;
}

std::string RandomWord(Rng& rng) {
  static const char kChars[] =
      "ABCDEFGHJKLMNPQRSTUVWXYZ0123456789abcdefghkmnpqrstuvwxyz#&%";
  const int n = RandInt(rng, 3, 9);
  std::string s;
  for (int i = 0; i < n; ++i) s += kChars[RandInt(rng, 0, sizeof(kChars) - 2)];
  return s;
}

void DrawText(Rng& rng, cv::Mat* img, double scale_lo, double scale_hi,
              const cv::Scalar& color) {
  static const int kFonts[] = {
      cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_DUPLEX,
      cv::FONT_HERSHEY_COMPLEX, cv::FONT_HERSHEY_TRIPLEX,
      cv::FONT_HERSHEY_PLAIN};
  const int font = kFonts[RandInt(rng, 0, 4)];
  const double scale = RandReal(rng, scale_lo, scale_hi);
  const int thickness =
      std::max(1, static_cast<int>(scale * RandReal(rng, 1, 2.5)));
  const cv::Point org(RandInt(rng, -20, img->cols - 20),
                      RandInt(rng, 10, img->rows + 10));
  cv::putText(*img, RandomWord(rng), org, font, scale, color, thickness,
              cv::LINE_AA);
}

void DrawShape(Rng& rng, cv::Mat* img, int size_lo, int size_hi) {
  const cv::Point c(RandInt(rng, 0, img->cols), RandInt(rng, 0, img->rows));
  const int s = RandInt(rng, size_lo, size_hi);
  const cv::Scalar color = RandColor(rng);
  const int filled = RandInt(rng, 0, 2) == 0 ? RandInt(rng, 1, 4) : cv::FILLED;
  switch (RandInt(rng, 0, 4)) {
    case 0:
      cv::circle(*img, c, s / 2, color, filled, cv::LINE_AA);
      break;
    case 1:
      cv::rectangle(*img, cv::Rect(c.x - s / 2, c.y - s / 3, s, s * 2 / 3 + 1),
                    color, filled, cv::LINE_AA);
      break;
    case 2:
      cv::ellipse(*img, c, cv::Size(s / 2 + 1, s / 4 + 1),
                  RandReal(rng, 0, 180), 0, 360, color, filled, cv::LINE_AA);
      break;
    case 3: {
      std::vector<cv::Point> poly;
      const int n = RandInt(rng, 3, 6);
      for (int i = 0; i < n; ++i) {
        poly.emplace_back(c.x + RandInt(rng, -s, s) / 2,
                          c.y + RandInt(rng, -s, s) / 2);
      }
      cv::fillPoly(*img, std::vector<std::vector<cv::Point>>{poly}, color,
                   cv::LINE_AA);
      break;
    }
    default:
      cv::line(*img, c, c + cv::Point(RandInt(rng, -s, s), RandInt(rng, -s, s)),
               color, RandInt(rng, 1, 5), cv::LINE_AA);
  }
}

cv::Mat Mixed(Rng& rng, int w, int h) {
  cv::Mat img = ColorField(rng, w, h, 6, 40, 220);
  const double area = static_cast<double>(w) * h;
  // Element sizes scale with the texture so that, seen at the usual 2-4x
  // minification, most of them stay larger than a few pixels (features that
  // survive changes of viewpoint).
  const int size_lo = std::max(4, std::min(w, h) / 50);
  const int size_hi = std::max(8, std::min(w, h) / 8);
  const int shapes = static_cast<int>(area / 500);
  for (int i = 0; i < shapes; ++i) DrawShape(rng, &img, size_lo, size_hi);
  const int words = static_cast<int>(area / 3000);
  const double text_scale = std::max(0.4, std::min(w, h) / 512.0);
  for (int i = 0; i < words; ++i) {
    DrawText(rng, &img, 0.6 * text_scale, 2.0 * text_scale, RandColor(rng));
  }
  return img;
}

cv::Mat Checker(Rng& rng, int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  const int cell = RandInt(rng, std::max(8, w / 16), std::max(9, w / 8));
  const cv::Scalar a = RandColor(rng, 0, 120), b = RandColor(rng, 130, 255);
  for (int y = 0; y < h; y += cell)
    for (int x = 0; x < w; x += cell)
      cv::rectangle(img, cv::Rect(x, y, cell, cell),
                    ((x / cell + y / cell) % 2) ? a : b, cv::FILLED);
  const int dots = static_cast<int>(static_cast<double>(w) * h / 1500);
  for (int i = 0; i < dots; ++i) {
    cv::circle(img, cv::Point(RandInt(rng, 0, w), RandInt(rng, 0, h)),
               RandInt(rng, 2, cell / 3 + 2), RandColor(rng), cv::FILLED,
               cv::LINE_AA);
  }
  for (int i = 0; i < w * h / 8000; ++i)
    DrawText(rng, &img, 0.4, 1.0, RandColor(rng));
  return img;
}

cv::Mat Label(Rng& rng, int w, int h) {
  cv::Mat img(h, w, CV_8UC3, RandColor(rng, 200, 250));
  const int line_height = RandInt(rng, 18, 30);
  for (int y = line_height; y < h; y += line_height) {
    int x = RandInt(rng, 2, 20);
    while (x < w) {
      const std::string word = RandomWord(rng);
      const double scale = line_height / 34.0;
      cv::putText(img, word, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale,
                  RandColor(rng, 0, 90), 1 + (RandInt(rng, 0, 3) == 0),
                  cv::LINE_AA);
      int baseline = 0;
      x += cv::getTextSize(word, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline)
               .width +
           RandInt(rng, 8, 20);
    }
  }
  for (int i = 0; i < 4; ++i) DrawShape(rng, &img, w / 12, w / 5);
  return img;
}

cv::Mat Clutter(Rng& rng, int w, int h) {
  cv::Mat img = ColorField(rng, w, h, 4, 30, 230);
  const int big = std::max(10, std::min(w, h) / 3);
  for (int i = 0; i < 60; ++i) DrawShape(rng, &img, big / 4, big);
  const int shapes = static_cast<int>(static_cast<double>(w) * h / 1500);
  for (int i = 0; i < shapes; ++i) DrawShape(rng, &img, 4, big / 4);
  for (int i = 0; i < w * h / 6000; ++i)
    DrawText(rng, &img, 0.5, 2.5, RandColor(rng));
  return img;
}

cv::Mat Plain(Rng& rng, int w, int h) {
  cv::Mat img(h, w, CV_8UC3, RandColor(rng, 60, 200));
  cv::Mat noise(h, w, CV_8UC3);
  cv::RNG cvrng(rng());
  cvrng.fill(noise, cv::RNG::NORMAL, 0, 3);
  img += noise;
  cv::GaussianBlur(img, img, cv::Size(0, 0), 3.0);
  return img;
}

cv::Mat Noise(Rng& rng, int w, int h) {
  cv::Mat acc(h, w, CV_32FC3, cv::Scalar(0, 0, 0));
  double weight = 0, amp = 1.0;
  for (int cells = 4; cells <= std::max(w, h) / 2; cells *= 2) {
    cv::Mat layer = ColorField(rng, w, h, cells, 0, 255);
    cv::Mat f;
    layer.convertTo(f, CV_32FC3, amp);
    acc += f;
    weight += amp;
    amp *= 0.7;
  }
  cv::Mat out;
  acc.convertTo(out, CV_8UC3, 1.0 / weight);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

}  // namespace

TextureStyle ParseTextureStyle(const std::string& name) {
  if (name == "mixed") return TextureStyle::kMixed;
  if (name == "checker") return TextureStyle::kChecker;
  if (name == "label") return TextureStyle::kLabel;
  if (name == "clutter") return TextureStyle::kClutter;
  if (name == "plain") return TextureStyle::kPlain;
  if (name == "noise") return TextureStyle::kNoise;
  throw std::invalid_argument(
      "unknown texture style '" + name +
      "' (mixed, checker, label, clutter, plain, noise)");
}

std::string TextureStyleName(TextureStyle style) {
  switch (style) {
    case TextureStyle::kMixed:
      return "mixed";
    case TextureStyle::kChecker:
      return "checker";
    case TextureStyle::kLabel:
      return "label";
    case TextureStyle::kClutter:
      return "clutter";
    case TextureStyle::kPlain:
      return "plain";
    case TextureStyle::kNoise:
      return "noise";
  }
  return "mixed";
}

cv::Mat MakeTexture(TextureStyle style, int width, int height, uint32_t seed) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("MakeTexture: size must be positive");
  }
  // Mix the style into the seed so that styles sharing a seed differ.
  Rng rng(seed * 2654435761u + static_cast<uint32_t>(style) * 40503u + 1u);
  switch (style) {
    case TextureStyle::kMixed:
      return Mixed(rng, width, height);
    case TextureStyle::kChecker:
      return Checker(rng, width, height);
    case TextureStyle::kLabel:
      return Label(rng, width, height);
    case TextureStyle::kClutter:
      return Clutter(rng, width, height);
    case TextureStyle::kPlain:
      return Plain(rng, width, height);
    case TextureStyle::kNoise:
      return Noise(rng, width, height);
  }
  return Mixed(rng, width, height);
}

Texture Texture::FromImage(const cv::Mat& bgr8) {
  Texture t;
  cv::Mat level;
  bgr8.convertTo(level, CV_32FC3, 1.0 / 255.0);
  t.levels.push_back(level);
  // Each level averages 2x2 texels of the one before. Sampling assumes texel
  // centres at (i + 0.5) / width on every level, which area averaging keeps
  // (cv::pyrDown centres output texel i on input texel 2i instead, shifting
  // level L by 2^(L-1) - 0.5 texels of the full texture: a rendered board
  // corner moved by 0.5 px at 450 mm, measured in scene_test.cc).
  while (level.cols > 4 && level.rows > 4) {
    cv::Mat next;
    cv::resize(level, next,
               cv::Size((level.cols + 1) / 2, (level.rows + 1) / 2), 0, 0,
               cv::INTER_AREA);
    t.levels.push_back(next);
    level = next;
  }
  return t;
}

namespace {

cv::Vec3f Bilinear(const cv::Mat& img, float u, float v) {
  // Texture coordinate (0, 0) is the top-left corner of the texture, so
  // texel centres sit at (i + 0.5) / width.
  const float x = u * img.cols - 0.5f;
  const float y = v * img.rows - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  auto wrap = [](int i, int n) {
    i %= n;
    return i < 0 ? i + n : i;
  };
  const int x0 = wrap(static_cast<int>(fx), img.cols);
  const int x1 = wrap(x0 + 1, img.cols);
  const int y0 = wrap(static_cast<int>(fy), img.rows);
  const int y1 = wrap(y0 + 1, img.rows);
  const cv::Vec3f* r0 = img.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = img.ptr<cv::Vec3f>(y1);
  return (r0[x0] * (1 - ax) + r0[x1] * ax) * (1 - ay) +
         (r1[x0] * (1 - ax) + r1[x1] * ax) * ay;
}

}  // namespace

cv::Vec3f Texture::Sample(float u, float v, float lod) const {
  const int max_level = static_cast<int>(levels.size()) - 1;
  lod = std::clamp(lod, 0.0f, static_cast<float>(max_level));
  const int l0 = static_cast<int>(lod);
  const float a = lod - l0;
  const cv::Vec3f c0 = Bilinear(levels[l0], u, v);
  if (a < 1e-3f || l0 == max_level) return c0;
  return c0 * (1 - a) + Bilinear(levels[l0 + 1], u, v) * a;
}

}  // namespace scm::synth
