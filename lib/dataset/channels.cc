#include "dataset/channels.h"

#include <array>

namespace crossid {
namespace {

constexpr std::array<ChannelSpec, 80> kChannels{{
    {"t", "s", "time since the logger started"},
    {"x", "m", "north position (NED)"},
    {"y", "m", "east position (NED)"},
    {"z", "m", "down position (NED); altitude = -z"},
    {"vn", "m/s", "north ground velocity (GPS)"},
    {"ve", "m/s", "east ground velocity (GPS)"},
    {"vd", "m/s", "down ground velocity (GPS)"},
    {"u", "m/s", "body x velocity"},
    {"v", "m/s", "body y velocity"},
    {"w", "m/s", "body z velocity"},
    {"phi", "rad", "roll angle (Z-Y-X Euler)"},
    {"theta", "rad", "pitch angle (Z-Y-X Euler)"},
    {"psi", "rad", "yaw angle (Z-Y-X Euler)"},
    {"p", "rad/s", "body roll rate"},
    {"q", "rad/s", "body pitch rate"},
    {"r", "rad/s", "body yaw rate"},
    {"acx", "m/s^2", "body x acceleration, gravity removed"},
    {"acy", "m/s^2", "body y acceleration, gravity removed"},
    {"acz", "m/s^2", "body z acceleration, gravity removed"},
    {"ua", "1", "aileron input to the gyro"},
    {"ue", "1", "elevator input to the gyro"},
    {"uth", "1", "throttle input to the gyro"},
    {"ur", "1", "rudder input to the gyro"},
    {"m1", "1", "motor 1 (front-right) input"},
    {"m2", "1", "motor 2 (front-left) input"},
    {"m3", "1", "motor 3 (rear-left) input"},
    {"m4", "1", "motor 4 (rear-right) input"},
    {"mode", "-", "0 manual, 1 autopilot"},
    {"ctl_ua", "1", "autopilot aileron output"},
    {"ctl_ue", "1", "autopilot elevator output"},
    {"ctl_uth", "1", "autopilot throttle output"},
    {"ctl_ur", "1", "autopilot rudder output"},
    {"ref_phi", "rad", "roll reference"},
    {"ref_theta", "rad", "pitch reference"},
    {"ref_psi", "rad", "yaw reference"},
    {"ref_x", "m", "north position reference"},
    {"ref_y", "m", "east position reference"},
    {"ref_z", "m", "down position reference"},
    {"baro_alt", "m", "barometer altitude"},
    {"sonar_alt", "m", "sonar altitude"},
    {"gps_alt", "m", "GPS altitude"},
    {"lat", "deg", "GPS latitude"},
    {"lon", "deg", "GPS longitude"},
    {"airspeed", "m/s", "pitot airspeed"},
    // Channels of imported logs (crossid import; docs/import.md).
    {"sp_p", "rad/s", "roll rate setpoint"},
    {"sp_q", "rad/s", "pitch rate setpoint"},
    {"sp_r", "rad/s", "yaw rate setpoint"},
    {"sp_thrust", "1", "collective thrust setpoint, 0..1"},
    {"fx", "m/s^2", "body x specific force (accelerometer)"},
    {"fy", "m/s^2", "body y specific force (accelerometer)"},
    {"fz", "m/s^2", "body z specific force (accelerometer)"},
    {"ctl_roll", "1", "roll torque command (mixer input)"},
    {"ctl_pitch", "1", "pitch torque command (mixer input)"},
    {"ctl_yaw", "1", "yaw torque command (mixer input)"},
    {"ctl_thrust", "1", "thrust command (mixer input), 0..1"},
    {"gyro_raw_p", "rad/s", "unfiltered roll rate"},
    {"gyro_raw_q", "rad/s", "unfiltered pitch rate"},
    {"gyro_raw_r", "rad/s", "unfiltered yaw rate"},
    {"nav_state", "-", "PX4 navigation state (0 manual, 10 acro, ...)"},
    {"axisP_0", "-", "Betaflight roll P term"},
    {"axisP_1", "-", "Betaflight pitch P term"},
    {"axisP_2", "-", "Betaflight yaw P term"},
    {"axisI_0", "-", "Betaflight roll I term"},
    {"axisI_1", "-", "Betaflight pitch I term"},
    {"axisI_2", "-", "Betaflight yaw I term"},
    {"axisD_0", "-", "Betaflight roll D term"},
    {"axisD_1", "-", "Betaflight pitch D term"},
    {"axisD_2", "-", "Betaflight yaw D term"},
    {"axisF_0", "-", "Betaflight roll feed-forward term"},
    {"axisF_1", "-", "Betaflight pitch feed-forward term"},
    {"axisF_2", "-", "Betaflight yaw feed-forward term"},
    {"ap_mode", "-", "ArduPilot flight mode number (MODE.ModeNum)"},
    {"sid_p", "rad/s", "ArduPilot SystemID: roll rate (SIDD.Gx)"},
    {"sid_q", "rad/s", "ArduPilot SystemID: pitch rate (SIDD.Gy)"},
    {"sid_r", "rad/s", "ArduPilot SystemID: yaw rate (SIDD.Gz)"},
    {"sid_ax", "m/s^2", "ArduPilot SystemID: body x acceleration (SIDD.Ax)"},
    {"sid_ay", "m/s^2", "ArduPilot SystemID: body y acceleration (SIDD.Ay)"},
    {"sid_az", "m/s^2", "ArduPilot SystemID: body z acceleration (SIDD.Az)"},
    {"sid_targ", "-", "ArduPilot SystemID: the injected sweep (SIDD.Targ), the swept axis's units"},
    {"sid_f", "Hz", "ArduPilot SystemID: the sweep's instantaneous frequency (SIDD.F)"},
}};

}  // namespace

std::span<const ChannelSpec> KnownChannels() { return {kChannels.data(), kChannels.size()}; }

const ChannelSpec* FindChannelSpec(std::string_view name) {
  for (const auto& c : kChannels) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string_view ChannelUnit(std::string_view name) {
  const ChannelSpec* c = FindChannelSpec(name);
  return c ? c->unit : std::string_view();
}

const std::vector<std::string>& DefaultColumns() {
  static const std::vector<std::string> kDefault = {
      "t",   "x",   "y",   "z",  "u",  "v",   "w",  "phi", "theta", "psi", "p",  "q",   "r",
      "acx", "acy", "acz", "ua", "ue", "uth", "ur", "m1",  "m2",    "m3",  "m4", "mode"};
  return kDefault;
}

}  // namespace crossid
