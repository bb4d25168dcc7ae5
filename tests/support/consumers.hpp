// The consumers of magcal's exports, written from their projects' documentation and source, not
// from magcal's code: the parameter-file readers of Mission Planner / MAVProxy ("NAME,VALUE") and
// QGroundControl (tab-separated), and the formulas ArduPilot and PX4 apply with the parameters.
//   ArduPilot, AP_Compass_Backend::correct_field: field = M (s (raw + OFS)), s = COMPASS_SCALE,
//     M = [DIA_X ODI_X ODI_Y; ODI_X DIA_Y ODI_Z; ODI_Y ODI_Z DIA_Z], milligauss, body frame.
//   PX4, calibration::Magnetometer::Correct: field = R (S (raw - OFF)), S from XSCALE..ZSCALE and
//     XODIAG (0,1), YODIAG (0,2), ZODIAG (1,2), gauss; px4_apply leaves out R (CAL_MAGn_ROT).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <map>
#include <sstream>
#include <string>

namespace magcal::test {

// NAME -> value from "NAME,VALUE" lines ('#' comments), as Mission Planner and MAVProxy read.
inline std::map<std::string, double> ardupilot_params(const std::string& text) {
  std::map<std::string, double> p;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    EXPECT_NE(comma, std::string::npos) << line;
    p[line.substr(0, comma)] = std::stod(line.substr(comma + 1));
  }
  return p;
}

// NAME -> value from QGroundControl's "vehicle<TAB>component<TAB>NAME<TAB>VALUE<TAB>type" lines.
inline std::map<std::string, double> px4_params(const std::string& text) {
  std::map<std::string, double> p;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream f(line);
    std::string vehicle, component, name, value, type;
    EXPECT_TRUE(std::getline(f, vehicle, '\t') && std::getline(f, component, '\t') &&
                std::getline(f, name, '\t') && std::getline(f, value, '\t') &&
                std::getline(f, type))
        << line;
    EXPECT_EQ(vehicle, "1");
    EXPECT_EQ(type, "9");  // MAV_PARAM_TYPE_REAL32
    p[name] = std::stod(value);
  }
  return p;
}

// ArduPilot's correct_field on a body-frame raw sample in mGauss.
inline Eigen::Vector3d ardupilot_apply(std::map<std::string, double> p, const std::string& sfx,
                                       const Eigen::Vector3d& raw_mg) {
  const auto v = [&](const std::string& name) {
    EXPECT_TRUE(p.count(name)) << name;
    return p[name];
  };
  const Eigen::Vector3d ofs(v("COMPASS_OFS" + sfx + "_X"), v("COMPASS_OFS" + sfx + "_Y"),
                            v("COMPASS_OFS" + sfx + "_Z"));
  Eigen::Matrix3d m;
  const double dx = v("COMPASS_DIA" + sfx + "_X"), dy = v("COMPASS_DIA" + sfx + "_Y"),
               dz = v("COMPASS_DIA" + sfx + "_Z"), ox = v("COMPASS_ODI" + sfx + "_X"),
               oy = v("COMPASS_ODI" + sfx + "_Y"), oz = v("COMPASS_ODI" + sfx + "_Z");
  m << dx, ox, oy, ox, dy, oz, oy, oz, dz;
  const double scale = v("COMPASS_SCALE" + sfx);
  return m * (scale * (raw_mg + ofs));
}

// PX4's Magnetometer::Correct without the rotation, on a sensor-frame raw sample in gauss.
inline Eigen::Vector3d px4_apply(std::map<std::string, double> p, int n,
                                 const Eigen::Vector3d& raw_g) {
  const auto v = [&](const char* name) {
    const std::string key = "CAL_MAG" + std::to_string(n) + "_" + name;
    EXPECT_TRUE(p.count(key)) << key;
    return p[key];
  };
  const Eigen::Vector3d off(v("XOFF"), v("YOFF"), v("ZOFF"));
  Eigen::Matrix3d s;
  s << v("XSCALE"), v("XODIAG"), v("YODIAG"), v("XODIAG"), v("YSCALE"), v("ZODIAG"), v("YODIAG"),
      v("ZODIAG"), v("ZSCALE");
  return s * (raw_g - off);
}

}  // namespace magcal::test
