#include "flock_slam/io/map_image.h"

#include "flock_slam/io/paths.h"

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace flock_slam::io {
namespace {

std::string base_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// Next whitespace-separated token of a PGM header, skipping '#' comments.
std::string next_token(std::istream& in) {
  std::string token;
  int c;
  while ((c = in.get()) != EOF) {
    if (c == '#') {
      while ((c = in.get()) != EOF && c != '\n') {
      }
      continue;
    }
    if (std::isspace(c)) {
      if (!token.empty()) return token;
      continue;
    }
    token.push_back(static_cast<char>(c));
  }
  return token;
}

template <typename T>
T required(const YAML::Node& root, const char* key, const std::string& path) {
  if (!root[key]) throw std::runtime_error(path + ": missing key '" + key + "'");
  try {
    return root[key].as<T>();
  } catch (const YAML::Exception& error) {
    throw std::runtime_error(path + ": key '" + key + "' has the wrong type: " + error.what());
  }
}

}  // namespace

CellState MapImage::state(int column, int row_from_top) const {
  const double value = pixel(column, row_from_top);
  const double occupancy = negate ? value / 255.0 : (255.0 - value) / 255.0;
  if (occupancy > occupied_thresh) return CellState::kOccupied;
  if (occupancy < free_thresh) return CellState::kFree;
  return CellState::kUnknown;
}

void read_pgm(const std::string& path, int* width, int* height, std::vector<std::uint8_t>* pixels) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open image '" + path + "'");
  const std::string magic = next_token(in);
  if (magic != "P5" && magic != "P2") {
    throw std::runtime_error("'" + path + "' is not a PGM image (magic '" + magic + "')");
  }
  int w = 0, h = 0, maxval = 0;
  try {
    w = std::stoi(next_token(in));
    h = std::stoi(next_token(in));
    maxval = std::stoi(next_token(in));
  } catch (const std::exception&) {
    throw std::runtime_error("'" + path + "': malformed PGM header");
  }
  if (w <= 0 || h <= 0 || w > 100000 || h > 100000 || maxval <= 0 || maxval > 255) {
    throw std::runtime_error("'" + path + "': unsupported PGM size or depth");
  }
  pixels->assign(static_cast<std::size_t>(w) * h, 0);
  if (magic == "P5") {
    in.read(reinterpret_cast<char*>(pixels->data()), static_cast<std::streamsize>(pixels->size()));
    if (in.gcount() != static_cast<std::streamsize>(pixels->size())) {
      throw std::runtime_error("'" + path + "': image data is truncated");
    }
  } else {
    for (std::uint8_t& p : *pixels) {
      const std::string token = next_token(in);
      if (token.empty()) throw std::runtime_error("'" + path + "': image data is truncated");
      p = static_cast<std::uint8_t>(std::stoi(token));
    }
  }
  if (maxval != 255) {
    for (std::uint8_t& p : *pixels) p = static_cast<std::uint8_t>(std::lround(p * 255.0 / maxval));
  }
  *width = w;
  *height = h;
}

MapImage load_map_image(const std::string& yaml_path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(yaml_path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error("cannot open map file '" + yaml_path + "'");
  } catch (const YAML::Exception& error) {
    throw std::runtime_error("'" + yaml_path + "' is not valid YAML: " + error.what());
  }
  MapImage map;
  const std::string image = required<std::string>(root, "image", yaml_path);
  map.resolution_m = required<double>(root, "resolution", yaml_path);
  const std::vector<double> origin = required<std::vector<double>>(root, "origin", yaml_path);
  if (!(map.resolution_m > 0.0) || !std::isfinite(map.resolution_m)) {
    throw std::runtime_error(yaml_path + ": resolution must be positive");
  }
  if (origin.size() != 3) throw std::runtime_error(yaml_path + ": origin must be [x, y, yaw]");
  map.origin_x_m = origin[0];
  map.origin_y_m = origin[1];
  map.origin_yaw_rad = origin[2];
  if (root["negate"]) map.negate = root["negate"].as<int>() != 0;
  if (root["occupied_thresh"]) map.occupied_thresh = root["occupied_thresh"].as<double>();
  if (root["free_thresh"]) map.free_thresh = root["free_thresh"].as<double>();
  const std::string image_path = resolve_beside(yaml_path, image);
  read_pgm(image_path, &map.width, &map.height, &map.pixels);
  return map;
}

void write_map_image(const std::string& yaml_path, const std::string& pgm_path, const MapImage& map) {
  if (map.pixels.size() != static_cast<std::size_t>(map.width) * map.height) {
    throw std::runtime_error("map image size does not match its pixel buffer");
  }
  {
    std::ofstream pgm(pgm_path, std::ios::binary);
    if (!pgm) throw std::runtime_error("cannot write image '" + pgm_path + "'");
    pgm << "P5\n" << map.width << ' ' << map.height << "\n255\n";
    pgm.write(reinterpret_cast<const char*>(map.pixels.data()),
              static_cast<std::streamsize>(map.pixels.size()));
    if (!pgm) throw std::runtime_error("error while writing image '" + pgm_path + "'");
  }
  std::ofstream yaml(yaml_path);
  if (!yaml) throw std::runtime_error("cannot write map file '" + yaml_path + "'");
  const std::string image =
      folder_of(yaml_path) == folder_of(pgm_path) ? base_name(pgm_path) : pgm_path;
  std::ostringstream text;
  text.precision(9);
  text << "image: " << image << "\nresolution: " << map.resolution_m << "\norigin: ["
       << map.origin_x_m << ", " << map.origin_y_m << ", " << map.origin_yaw_rad
       << "]\nnegate: " << (map.negate ? 1 : 0) << "\noccupied_thresh: " << map.occupied_thresh
       << "\nfree_thresh: " << map.free_thresh << "\n";
  yaml << text.str();
  if (!yaml) throw std::runtime_error("error while writing map file '" + yaml_path + "'");
}

}  // namespace flock_slam::io
