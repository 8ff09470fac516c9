#include "vehicle/vehicle_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "common/error.h"
#include "test_util.h"

namespace crossid {
namespace {

const std::string kThesis = std::string(CROSSID_SOURCE_DIR) + "/data/vehicles/thesis.yaml";

std::string ErrorOf(const std::string& yaml) {
  try {
    VehicleFile::Parse(yaml, "vehicle.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VehicleFile, ReadsTheReferenceVehicle) {
  const VehicleFile f = VehicleFile::Load(kThesis);
  const Vehicle& v = f.params;
  EXPECT_EQ(*v.vehicle.mass, 1.37);
  EXPECT_EQ(*v.vehicle.arm_length, 0.325);
  EXPECT_EQ(v.vehicle.inertia->Jzz, 0.05423);
  EXPECT_EQ(*v.rotor.K_f, 3.8738);
  EXPECT_EQ(*v.rotor.tau_f, 0.095583);
  EXPECT_EQ(*v.rotor.d, 0.013);
  EXPECT_EQ(v.gyro_hover.roll->K, -0.8628);
  EXPECT_EQ(v.gyro_hover.pitch->tau2, 0.079119);
  EXPECT_EQ(v.gyro_hover.roll->delay, 0.1);
  EXPECT_EQ(v.gyro_hover.yaw_rate->tau, 0.37029);
  EXPECT_EQ(v.gyro_cruise.roll_rate->K, -2.3167);
  EXPECT_EQ(v.gyro_cruise.pitch_rate->delay, 0.0);
  EXPECT_EQ(v.trim->uth, 0.18);
  EXPECT_EQ(v.trim->phi, -0.0381);
  EXPECT_EQ(v.control.pitch->kp, 60.0);
  EXPECT_EQ(v.control.heading->ki, 0.0001);
  EXPECT_EQ(v.servo->channels.at("uth"), 2);
  EXPECT_EQ(v.servo->pulse_center_us, 1500.0);
}

TEST(VehicleFile, TypedErrorsNameTheKeyAndValue) {
  EXPECT_EQ(ErrorOf("rotor: {tau_f: abc}"),
            "vehicle.yaml: rotor.tau_f must be a positive number, found \"abc\"");
  EXPECT_EQ(ErrorOf("rotor: {tau_f: -0.1}"),
            "vehicle.yaml: rotor.tau_f must be a positive number, found \"-0.1\"");
  EXPECT_EQ(ErrorOf("rotor: {K_f: [1, 2]}"),
            "vehicle.yaml: rotor.K_f must be a positive number, found a list");
  EXPECT_EQ(ErrorOf("vehicle: {mass: 0}"),
            "vehicle.yaml: vehicle.mass must be a positive number, found \"0\"");
  EXPECT_EQ(ErrorOf("vehicle: {inertia: {Jxx: 1, Jyy: 1}}"), "");  // partial: a rig measured two axes so far
  EXPECT_EQ(ErrorOf("vehicle: {inertia: {Jxx: 1, Jyy: -1}}"),
            "vehicle.yaml: vehicle.inertia.Jyy must be a positive number, found \"-1\"");
  EXPECT_EQ(ErrorOf("gyro: {hover: {roll: {K: 1, tau1: 0.1, delay: -1}}}"),
            "vehicle.yaml: gyro.hover.roll.delay must be a number >= 0, found \"-1\"");
  EXPECT_EQ(ErrorOf("gyro: {cruise: {roll_rate: {tau: 0.1}}}"),
            "vehicle.yaml: gyro.cruise.roll_rate.K is missing");
  // A rate model's tau may be 0, the gain with a delay that identify writes for a lag below one
  // sample (issue 28); the hover poles and tau_f may not.
  EXPECT_EQ(
      ErrorOf("gyro: {cruise: {roll_rate: {K: -2.3, tau: 0, delay: 0.004, std: {K: 0.01, delay: 1e-4}}}}"),
      "");
  EXPECT_EQ(ErrorOf("gyro: {cruise: {roll_rate: {K: -2.3, tau: -0.01}}}"),
            "vehicle.yaml: gyro.cruise.roll_rate.tau must be a number >= 0, found \"-0.01\"");
  EXPECT_EQ(ErrorOf("gyro: {hover: {roll: {K: 1, tau1: 0.1, tau2: 0}}}"),
            "vehicle.yaml: gyro.hover.roll.tau2 must be a positive number, found \"0\"");
  // process.NAME (identify process): its structure, channels and parameters, checked as the gyro's.
  EXPECT_EQ(
      ErrorOf("process: {a: {structure: P2ZD, input: ua, output: p, K: 1, Tp1: 0.1, Tp2: 0.01, Tz: -0.02, "
              "Td: 0.01}}"),
      "");  // a zero may be negative (non-minimum phase)
  EXPECT_EQ(
      ErrorOf("process: {a: {structure: P4, input: ua, output: p, K: 1}}"),
      "vehicle.yaml: process.a.structure must be P0, P1, P2 or P3 with D (delay) and one of I (integrator; "
      "P0, P1, P2), Z (zero; P2) or U (underdamped; P2), found \"P4\"");
  EXPECT_EQ(ErrorOf("process: {a: {structure: P1, output: p, K: 1, Tp1: 0.1}}"),
            "vehicle.yaml: process.a.input is missing");
  EXPECT_EQ(ErrorOf("process: {a: {structure: P1, input: ua, output: p, K: 1, Tp1: 0}}"),
            "vehicle.yaml: process.a.Tp1 must be a positive number, found \"0\"");
  EXPECT_EQ(ErrorOf("process: {a: {structure: P1, input: ua, output: p, K: 1}}"),
            "vehicle.yaml: process.a.Tp1 is missing");
  EXPECT_EQ(ErrorOf("process: {a: {structure: P0D, input: [u], output: p, K: 1}}"),
            "vehicle.yaml: process.a.input must be a name, found a list");
  EXPECT_EQ(ErrorOf("process: {a: 3}"), "vehicle.yaml: process.a must be a map, found \"3\"");
  EXPECT_EQ(ErrorOf("rotor: 5"), "vehicle.yaml: rotor must be a map, found \"5\"");
  EXPECT_EQ(ErrorOf("format: crossid-params/9"),
            "vehicle.yaml: format must be crossid-params/1, found \"crossid-params/9\"");
  EXPECT_EQ(ErrorOf("- a\n- b\n"),
            "vehicle.yaml: a vehicle file is a YAML map of sections (format, vehicle, rotor, ...)");
  EXPECT_EQ(ErrorOf(""), "vehicle.yaml: empty vehicle file");
  EXPECT_EQ(ErrorOf("trim: {inputs: {uth: 1.5}}"), "vehicle.yaml: trim.inputs must lie in -1..1, found 1.5");
  EXPECT_EQ(ErrorOf("servo: {channels: {ua: 0, ue: 0}}"),
            "vehicle.yaml: servo.channels.ue uses output 0 twice");
  EXPECT_EQ(
      ErrorOf("servo: {pulse_us: {min: 100, center: 1500, max: 2000}}"),
      "vehicle.yaml: servo.pulse_us must satisfy 250 <= min < center < max <= 2750 us, found 100 1500 2000");
  const std::string bad = ErrorOf("rotor: {K_f: 1\nvehicle: [");
  EXPECT_EQ(bad.rfind("vehicle.yaml:", 0), 0u);
  EXPECT_NE(bad.find("not valid YAML"), std::string::npos);
  EXPECT_EQ(ErrorOf("unknown_section: {a: 1}\nrotor: {K_f: 2, mystery: x}"), "");  // unknown keys are ignored
}

TEST(VehicleFile, MissingFile) {
  test::TempDir dir;
  try {
    VehicleFile::Load(dir.File("v.yaml"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), dir.File("v.yaml") + ": no such vehicle file");
  }
}

TEST(VehicleFile, MergeKeepsEveryOtherKey) {
  test::TempDir dir;
  const std::string p = dir.File("v.yaml");
  test::WriteText(p, test::ReadText(kThesis));
  YAML::Node up;
  up["rotor"]["K_f"] = NumberNode(4.125);
  up["rotor"]["std"]["K_f"] = NumberNode(0.02);
  up["rotor"]["fit"]["thrust"] = NumberNode(91.3);
  MergeIntoVehicleFile(p, up);
  const VehicleFile f = VehicleFile::Load(p);
  EXPECT_EQ(*f.params.rotor.K_f, 4.125);
  EXPECT_EQ(*f.params.rotor.tau_f, 0.095583);  // sibling kept
  EXPECT_EQ(f.root["rotor"]["std"]["K_f"].Scalar(), "0.02");
  EXPECT_EQ(f.params.gyro_hover.roll->K, -0.8628);  // other sections kept
  EXPECT_EQ(*f.params.vehicle.mass, 1.37);
  EXPECT_EQ(f.params.servo->channels.size(), 4u);
  // Every scalar that the update did not touch reads back as the same text.
  const VehicleFile orig = VehicleFile::Load(kThesis);
  EXPECT_EQ(f.root["gyro"]["cruise"]["pitch_rate"]["tau"].Scalar(),
            orig.root["gyro"]["cruise"]["pitch_rate"]["tau"].Scalar());
  EXPECT_EQ(f.root["control"]["x"]["kd"].Scalar(), "0.001");
}

TEST(VehicleFile, MergeCreatesAMissingFile) {
  test::TempDir dir;
  const std::string p = dir.File("new.yaml");
  YAML::Node up;
  up["vehicle"]["mass"] = NumberNode(1.5);
  MergeIntoVehicleFile(p, up);
  const VehicleFile f = VehicleFile::Load(p);
  EXPECT_EQ(f.root["format"].Scalar(), "crossid-params/1");
  EXPECT_EQ(*f.params.vehicle.mass, 1.5);
}

TEST(VehicleFile, NumbersReadBackBitForBit) {
  test::TempDir dir;
  const std::string p = dir.File("v.yaml");
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> u(1e-6, 10.0);
  for (int i = 0; i < 200; ++i) {
    const double a = u(rng) * std::pow(10.0, static_cast<int>(rng() % 9) - 4);
    YAML::Node up;
    up["rotor"]["tau_f"] = NumberNode(a);
    MergeIntoVehicleFile(p, up);
    const double b = *VehicleFile::Load(p).params.rotor.tau_f;
    ASSERT_EQ(std::memcmp(&a, &b, sizeof a), 0) << a << " vs " << b;
  }
}

TEST(VehicleFile, InvalidMergeLeavesTheFileByteForByte) {
  test::TempDir dir;
  const std::string p = dir.File("v.yaml");
  const std::string old = test::ReadText(kThesis);
  test::WriteText(p, old);
  YAML::Node up;
  up["rotor"]["tau_f"] = NumberNode(-1.0);  // the merged file would be invalid
  EXPECT_THROW(MergeIntoVehicleFile(p, up), Error);
  EXPECT_EQ(test::ReadText(p), old);
  // A broken existing file is not overwritten either.
  test::WriteText(p, "rotor: {K_f: [\n");
  YAML::Node ok;
  ok["vehicle"]["mass"] = NumberNode(1.0);
  EXPECT_THROW(MergeIntoVehicleFile(p, ok), Error);
  EXPECT_EQ(test::ReadText(p), "rotor: {K_f: [\n");
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

TEST(VehicleFile, ReplaceDropsStaleKeysOfOneSectionOnly) {
  test::TempDir dir;
  const std::string p = dir.File("v.yaml");
  test::WriteText(p, test::ReadText(kThesis));
  YAML::Node up;
  up["gyro"]["hover"]["roll"]["K"] = NumberNode(-0.9);
  up["gyro"]["hover"]["roll"]["tau1"] = NumberNode(0.08);
  MergeIntoVehicleFile(p, up, {"gyro.hover.roll"});
  const VehicleFile f = VehicleFile::Load(p);
  EXPECT_FALSE(f.root["gyro"]["hover"]["roll"]["delay"]);  // the old key is gone
  EXPECT_EQ(f.params.gyro_hover.roll->tau2, 0.08);         // tau2 defaults to tau1
  EXPECT_EQ(f.params.gyro_hover.pitch->K, -0.59151);       // siblings kept
  EXPECT_EQ(*f.params.rotor.K_f, 3.8738);
}

// The typed writers: what identify writes reads back into the same structs, bit for bit, and a
// replaced section keeps its place among its siblings.
TEST(VehicleFile, TypedWritersReadBackBitForBitAndKeepKeyOrder) {
  test::TempDir dir;
  const std::string p = dir.File("v.yaml");
  test::WriteText(p, test::ReadText(kThesis));
  const auto order = [&](const char* mode) {
    std::vector<std::string> keys;
    for (const auto& kv : VehicleFile::Load(p).root["gyro"][mode]) keys.push_back(kv.first.as<std::string>());
    return keys;
  };
  const std::vector<std::string> before = order("hover");
  ASSERT_GE(before.size(), 2u);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.001, 2.0);
  const GyroHover<> roll{-U(rng), U(rng), U(rng), U(rng)}, sd{U(rng), U(rng), U(rng), std::nan("")};
  const FirstOrderRate<> rate{-U(rng), U(rng), U(rng)}, rsd{U(rng), U(rng), U(rng)};
  const RotorThrust<> thrust{U(rng), U(rng), U(rng)}, tsd{U(rng), U(rng), U(rng)};
  const YawTorque<> yaw{U(rng), {}}, ysd{U(rng), {}};
  const FitRecord rec{87.654321, {{"a.log", 1.5, 99.25}, {"b.log", 0.0, 50.0}}};
  MergeIntoVehicleFile(p, UpdateAt("gyro.hover.roll", GyroHoverSection(roll, sd, rec)), {"gyro.hover.roll"});
  MergeIntoVehicleFile(p, UpdateAt("gyro.cruise.pitch_rate", FirstOrderRateSection(rate, rsd, true, rec)),
                       {"gyro.cruise.pitch_rate"});
  MergeIntoVehicleFile(p, UpdateAt("rotor", RotorThrustKeys(thrust, tsd, true, rec)));
  MergeIntoVehicleFile(p, UpdateAt("rotor", YawTorqueKeys(yaw, ysd, rec)));
  const VehicleFile vf = VehicleFile::Load(p);
  const Vehicle& v = vf.params;
  ASSERT_TRUE(v.gyro_hover.roll && v.gyro_cruise.pitch_rate);
  EXPECT_EQ(v.gyro_hover.roll->K, roll.K);
  EXPECT_EQ(v.gyro_hover.roll->tau1, roll.tau1);
  EXPECT_EQ(v.gyro_hover.roll->tau2, roll.tau2);
  EXPECT_EQ(v.gyro_hover.roll->delay, roll.delay);
  EXPECT_EQ(v.gyro_cruise.pitch_rate->K, rate.K);
  EXPECT_EQ(v.gyro_cruise.pitch_rate->tau, rate.tau);
  EXPECT_EQ(v.gyro_cruise.pitch_rate->delay, rate.delay);
  EXPECT_EQ(*v.rotor.K_f, thrust.K_f);
  EXPECT_EQ(*v.rotor.tau_f, thrust.tau_f);
  EXPECT_EQ(*v.rotor.d, yaw.d);
  const YAML::Node r = vf.root["gyro"]["hover"]["roll"];
  EXPECT_EQ(r["std"]["tau2"].as<double>(), sd.tau2);
  EXPECT_FALSE(r["std"]["delay"]);  // NaN: not written
  EXPECT_EQ(r["fit"].as<double>(), 87.65);
  ASSERT_TRUE(r["source"].IsSequence());
  EXPECT_EQ(r["source"][1]["log"].as<std::string>(), "b.log");
  EXPECT_EQ(vf.root["rotor"]["std"]["delay_f"].as<double>(), tsd.delay_f);
  EXPECT_EQ(vf.root["rotor"]["fit"]["yaw"].as<double>(), 87.65);
  EXPECT_EQ(vf.root["rotor"]["source_yaw"][0]["t1"].as<double>(), 99.25);
  // roll was replaced, not moved below pitch and yaw_rate.
  EXPECT_EQ(order("hover"), before);
  const YAML::Node rotor = vf.root["rotor"];
  EXPECT_TRUE(rotor["K_omega"]);  // the ground results beside the fit are kept
  // A process model (P2U with its delay) reads back as written, for validate (issue 29).
  ProcessP2U<> pu, psd;
  pu.K = -U(rng), pu.Tw = U(rng), pu.Zeta = U(rng), pu.Td = U(rng);
  psd.K = U(rng), psd.Tw = U(rng), psd.Zeta = U(rng), psd.Td = U(rng);
  MergeIntoVehicleFile(p, UpdateAt("process.roll", ProcessSection(pu, psd, true, "P2DU", "ua", "p", rec)),
                       {"process.roll"});
  const Vehicle w = VehicleFile::Load(p).params;
  ASSERT_EQ(w.processes.count("roll"), 1u);
  const ProcessSectionModel& pm = w.processes.at("roll");
  EXPECT_EQ(pm.structure, "P2DU");
  EXPECT_EQ(pm.input, "ua");
  EXPECT_EQ(pm.output, "p");
  EXPECT_TRUE(pm.delay);
  ASSERT_TRUE(std::holds_alternative<ProcessP2U<>>(pm.model));
  EXPECT_EQ(ParameterValues(pm.model), ParameterValues(pu));
}

TEST(VehicleFile, DottedKeys) {
  EXPECT_EQ(SplitDottedKey("gyro.hover.roll"), (std::vector<std::string>{"gyro", "hover", "roll"}));
  EXPECT_EQ(SplitDottedKey("rotor"), (std::vector<std::string>{"rotor"}));
  const YAML::Node up = UpdateAt("a.b", YAML::Node(3));
  EXPECT_EQ(up["a"]["b"].as<int>(), 3);
}

}  // namespace
}  // namespace crossid
