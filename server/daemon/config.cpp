#include "server/daemon/config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

#include "server/dds/names.hpp"
#include "server/live/source.hpp"

namespace server::daemon {

const char* to_string(SourceKind kind) {
  switch (kind) {
    case SourceKind::kSim: return "sim";
    case SourceKind::kDataset: return "dataset";
    case SourceKind::kCamera: return "camera";
    case SourceKind::kRos2: return "ros2";
    case SourceKind::kV4l2: return "v4l2";
  }
  return "?";
}

const char* to_string(Transport transport) {
  switch (transport) {
    case Transport::kSim: return "sim";
    case Transport::kSocketCan: return "socketcan";
    case Transport::kUdp: return "udp";
  }
  return "?";
}

const char* to_string(Pipeline pipeline) {
  switch (pipeline) {
    case Pipeline::kOdometry: return "odometry";
    case Pipeline::kOmff: return "omff";
    case Pipeline::kIms: return "ims";
  }
  return "?";
}

const char* version() { return ROBOTD_VERSION; }

Config::Config() {
  api.doc_root = ROBOTD_DEFAULT_DOC_ROOT;
  source.render = true;  // the default runs the navigator on the simulator, which needs depth frames
}

namespace {

using nlohmann::json;

const char* type_name(const json& j) {
  if (j.is_boolean()) return "boolean";
  if (j.is_number_integer() || j.is_number_unsigned()) return "integer";
  if (j.is_number()) return "number";
  return j.type_name();
}

/// A key-checking view of one JSON object: every getter marks its key used; finish() rejects the
/// rest. Errors name the full key path ("drive.max_linear_mps").
class Reader {
 public:
  Reader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
    if (!j_.is_object()) fail(path_.empty() ? "the document" : path_, "must be an object");
  }

  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  [[noreturn]] static void fail(const std::string& path, const std::string& what) {
    throw ConfigError("config: " + path + " " + what);
  }

  bool has(const std::string& key) const { return j_.contains(key); }

  const json* find(const std::string& key) {
    used_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }

  void string(const std::string& key, std::string& out) {
    if (const json* v = find(key)) {
      if (!v->is_string()) fail(key_path(key), std::string("must be a string, not ") + type_name(*v));
      out = v->get<std::string>();
    }
  }
  /// A string that stays nullopt when the key is absent.
  void optional_string(const std::string& key, std::optional<std::string>& out) {
    if (j_.contains(key)) {
      std::string value;
      string(key, value);
      out = value;
    } else {
      used_.insert(key);
    }
  }
  void boolean(const std::string& key, bool& out) {
    if (const json* v = find(key)) {
      if (!v->is_boolean()) fail(key_path(key), std::string("must be a boolean, not ") + type_name(*v));
      out = v->get<bool>();
    }
  }
  /// A finite number > 0 (when positive) or >= 0.
  void number(const std::string& key, double& out, bool positive) {
    if (const json* v = find(key)) {
      if (!v->is_number() || v->is_boolean())
        fail(key_path(key), std::string("must be a number, not ") + type_name(*v));
      const double x = v->get<double>();
      if (!std::isfinite(x) || (positive ? !(x > 0.0) : x < 0.0))
        fail(key_path(key), positive ? "must be > 0" : "must be >= 0");
      out = x;
    }
  }
  void optional_number(const std::string& key, std::optional<double>& out) {
    if (j_.contains(key) && j_.at(key).is_null()) {
      used_.insert(key);
      out.reset();
      return;
    }
    double x = out.value_or(0.0);
    if (j_.contains(key)) {
      number(key, x, true);
      out = x;
    } else {
      used_.insert(key);
    }
  }
  void integer(const std::string& key, std::int64_t& out, std::int64_t lo, std::int64_t hi) {
    if (const json* v = find(key)) {
      if (!(v->is_number_integer() || v->is_number_unsigned()))
        fail(key_path(key), std::string("must be an integer, not ") + type_name(*v));
      if (v->is_number_unsigned() && v->get<std::uint64_t>() >
                                         static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        fail(key_path(key), "is out of range");
      const std::int64_t x = v->get<std::int64_t>();
      if (x < lo || x > hi)
        fail(key_path(key), "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      out = x;
    }
  }
  /// An int-sized integer in [lo, hi].
  void integer(const std::string& key, int& out, int lo, int hi) {
    std::int64_t x = out;
    integer(key, x, lo, hi);
    out = static_cast<int>(x);
  }
  /// A string out of `choices`.
  std::optional<std::string> choice(const std::string& key, const std::vector<std::string>& choices) {
    std::string s;
    if (!j_.contains(key)) {
      used_.insert(key);
      return std::nullopt;
    }
    string(key, s);
    for (const auto& c : choices)
      if (c == s) return s;
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "\"" : ", \"") + c + "\"";
    fail(key_path(key), "is \"" + s + "\"; expected one of " + list);
  }
  /// The sub-object `key`, or nullopt when absent.
  std::optional<Reader> child(const std::string& key) {
    if (const json* v = find(key)) return Reader(*v, key_path(key));
    return std::nullopt;
  }
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key())) fail(key_path(it.key()), "is not a known key");
  }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> used_;
};

void read_source(Reader& r, SourceConfig& s) {
  // "kind" is the original key, "type" the issue-11 contract's; either, or both when they agree.
  const std::vector<std::string> kinds = {"sim", "dataset", "camera", "ros2", "v4l2"};
  const auto kind = r.choice("kind", kinds);
  const auto type = r.choice("type", kinds);
  if (kind && type && *kind != *type)
    Reader::fail("source.type", "is \"" + *type + "\" but source.kind is \"" + *kind + "\" (give one, or the same)");
  if (const auto k = kind ? kind : type) {
    if (*k == "sim") s.kind = SourceKind::kSim;
    if (*k == "dataset") s.kind = SourceKind::kDataset;
    if (*k == "camera") s.kind = SourceKind::kCamera;
    if (*k == "ros2") s.kind = SourceKind::kRos2;
    if (*k == "v4l2") s.kind = SourceKind::kV4l2;
  }
  r.string("scenario", s.scenario);
  std::int64_t seed = static_cast<std::int64_t>(s.seed);
  r.integer("seed", seed, 0, std::numeric_limits<std::int64_t>::max());
  s.seed = static_cast<std::uint64_t>(seed);
  r.number("speed_factor", s.speed_factor, true);
  r.boolean("render", s.render);
  r.string("dataset_path", s.dataset_path);
  r.number("replay_rate", s.replay_rate, true);

  // The live sources' keys: an error under another type (a typo'd type must not go unnoticed).
  const bool ros2 = s.kind == SourceKind::kRos2, v4l2 = s.kind == SourceKind::kV4l2;
  const auto only = [&](const char* key, bool applies, const char* which) {
    if (r.has(key) && !applies)
      Reader::fail(r.key_path(key), std::string("applies to source type ") + which + " only, not \"" +
                                        to_string(s.kind) + "\"");
  };
  for (const char* key : {"calibration_path", "pair_tolerance_s", "stream_timeout_s"}) only(key, ros2 || v4l2, "\"ros2\" or \"v4l2\"");
  for (const char* key : {"color_topic", "depth_topic", "camera_info_topic", "imu_topic", "wheels_topic",
                          "left_wheel_joint", "right_wheel_joint", "reliable", "max_stamp_age_s", "max_stamp_lead_s"})
    only(key, ros2, "\"ros2\"");
  for (const char* key : {"color_device", "depth_device", "width", "height", "fps", "depth_scale", "depth_registered"})
    only(key, v4l2, "\"v4l2\"");
  r.string("calibration_path", s.calibration_path);
  r.number("pair_tolerance_s", s.pair_tolerance_s, true);
  r.number("stream_timeout_s", s.stream_timeout_s, true);
  r.string("color_topic", s.color_topic);
  r.string("depth_topic", s.depth_topic);
  r.string("camera_info_topic", s.camera_info_topic);
  r.string("imu_topic", s.imu_topic);
  r.string("wheels_topic", s.wheels_topic);
  r.string("left_wheel_joint", s.left_wheel_joint);
  r.string("right_wheel_joint", s.right_wheel_joint);
  r.boolean("reliable", s.reliable);
  r.number("max_stamp_age_s", s.max_stamp_age_s, true);
  r.number("max_stamp_lead_s", s.max_stamp_lead_s, true);
  r.string("color_device", s.color_device);
  r.string("depth_device", s.depth_device);
  r.integer("width", s.width, 1, 8192);
  r.integer("height", s.height, 1, 8192);
  r.number("fps", s.fps, true);
  r.number("depth_scale", s.depth_scale, true);
  r.boolean("depth_registered", s.depth_registered);
  r.finish();
  if (s.kind == SourceKind::kCamera)
    Reader::fail("source.kind", "is \"camera\": use \"ros2\" (ROS 2 topics, e.g. the RealSense driver) or \"v4l2\" "
                                "(a camera on this computer); docs/hardware.md");
  if (s.kind == SourceKind::kDataset && s.dataset_path.empty())
    Reader::fail("source.dataset_path", "is required when source.kind is \"dataset\"");
  if (ros2) {
    if (s.color_topic.empty()) Reader::fail("source.color_topic", "cannot be empty (the engine needs color frames)");
    if (s.wheels_topic.empty() == false && (s.left_wheel_joint.empty() || s.right_wheel_joint.empty()))
      Reader::fail("source.left_wheel_joint", "and source.right_wheel_joint cannot be empty with a wheels_topic");
    if (s.left_wheel_joint == s.right_wheel_joint && !s.wheels_topic.empty())
      Reader::fail("source.right_wheel_joint", "must differ from source.left_wheel_joint");
  }
  if (v4l2) {
    if (s.color_device.empty()) Reader::fail("source.color_device", "cannot be empty");
    if (s.calibration_path.empty())
      Reader::fail("source.calibration_path", "is required for source type \"v4l2\" (V4L2 carries no intrinsics)");
    if (!s.depth_device.empty() && !s.depth_registered)
      Reader::fail("source.depth_device",
                   "needs source.depth_registered true: robotd uses V4L2 depth as registered to color and does not "
                   "register it, and a RealSense's Z16 node is in the depth imager's frame (other view, other "
                   "intrinsics). For a RealSense use the ros2 source with the driver's align_depth.enable:=true, or "
                   "leave depth_device out (docs/hardware.md)");
  }
}

void read_drive(Reader& r, DriveSection& d) {
  if (auto t = r.choice("transport", {"sim", "socketcan", "udp"})) {
    if (*t == "sim") d.transport = Transport::kSim;
    if (*t == "socketcan") d.transport = Transport::kSocketCan;
    if (*t == "udp") d.transport = Transport::kUdp;
  }
  r.string("interface", d.interface);
  r.string("udp_bind", d.udp_bind);
  r.string("udp_peer", d.udp_peer);
  r.integer("left_node_id", d.left_node_id, 1, 127);
  r.integer("right_node_id", d.right_node_id, 1, 127);
  r.optional_number("wheel_radius_m", d.wheel_radius_m);
  r.optional_number("track_width_m", d.track_width_m);
  r.number("max_linear_mps", d.max_linear_mps, true);
  r.number("max_angular_radps", d.max_angular_radps, true);
  r.number("watchdog_s", d.watchdog_s, true);
  r.finish();
  if (d.left_node_id == d.right_node_id)
    Reader::fail("drive.right_node_id", "must differ from drive.left_node_id");
  if (d.transport == Transport::kUdp && d.udp_peer.empty())
    Reader::fail("drive.udp_peer", "is required when drive.transport is \"udp\"");
}

void read_dds(Reader& r, DdsSection& d) {
  r.boolean("enabled", d.enabled);
  r.integer("domain_id", d.domain_id, 0, 232);
  r.string("robot_name", d.robot_name);
  r.string("config", d.config);
  r.finish();
  try {
    server::dds::validate_robot_name(d.robot_name);
  } catch (const std::invalid_argument& e) {
    Reader::fail("dds.robot_name", std::string("is invalid: ") + e.what());
  }
}

}  // namespace

Config parse_config(const std::string& json_text) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ConfigError(std::string("config: not valid JSON: ") + e.what());
  }
  Config c;
  Reader root(j, "");
  if (auto r = root.child("source")) read_source(*r, c.source);
  if (auto p = root.choice("pipeline", {"odometry", "omff", "ims"})) {
    if (*p == "odometry") c.pipeline = Pipeline::kOdometry;
    if (*p == "omff") c.pipeline = Pipeline::kOmff;
    if (*p == "ims") c.pipeline = Pipeline::kIms;
  }
  if (auto r = root.child("slam")) {
    r->boolean("loop", c.slam.loop);
    r->string("load_map", c.slam.load_map);
    r->string("save_map", c.slam.save_map);
    r->finish();
    for (const auto& [key, value] : {std::pair<const char*, const std::string*>{"load_map", &c.slam.load_map},
                                     {"save_map", &c.slam.save_map}}) {
      if (value->empty()) continue;
      if (c.pipeline == Pipeline::kOdometry)
        Reader::fail(std::string("slam.") + key, "needs a visual pipeline (\"omff\" or \"ims\"): the odometry keeps no map");
      if (!c.slam.loop)
        Reader::fail(std::string("slam.") + key, "needs slam.loop true: the map is the loop closure's");
    }
  }
  if (auto r = root.child("drive")) read_drive(*r, c.drive);

  if (auto r = root.child("api")) {
    r->string("listen", c.api.listen);
    r->string("token", c.api.token);
    r->optional_string("token_file", c.api.token_file);
    std::string doc_root;
    r->string("doc_root", doc_root);
    if (!doc_root.empty()) c.api.doc_root = doc_root;  // empty: the default
    r->finish();
  }
  if (auto r = root.child("dds")) read_dds(*r, c.dds);
  if (auto r = root.child("logging")) {
    if (auto l = r->choice("level", {"debug", "info", "warn", "error"})) {
      if (*l == "debug") c.log_level = LogLevel::kDebug;
      if (*l == "info") c.log_level = LogLevel::kInfo;
      if (*l == "warn") c.log_level = LogLevel::kWarn;
      if (*l == "error") c.log_level = LogLevel::kError;
    }
    r->finish();
  }
  if (auto r = root.child("nav")) {
    r->boolean("enabled", c.nav_enabled);
    r->finish();
  }
  // The visual pipelines and the navigator need camera frames: rendering follows them unless
  // given, and turning it off under them is an error.
  const bool needs_frames = c.source.kind == SourceKind::kSim && (c.pipeline != Pipeline::kOdometry || c.nav_enabled);
  const bool render_given = j.contains("source") && j["source"].contains("render");
  if (!render_given) c.source.render = needs_frames;
  if (render_given && !c.source.render && needs_frames) {
    const std::string who = c.pipeline != Pipeline::kOdometry
                                ? std::string("pipeline \"") + to_string(c.pipeline) + "\""
                                : std::string("nav.enabled");
    Reader::fail("source.render", "is false, but " + who + " needs camera frames (set it true or leave it out)");
  }
  if (auto r = root.child("output")) {
    std::string path;
    r->string("trajectory_path", path);
    if (!path.empty()) c.trajectory_path = path;
    r->finish();
  }
  root.finish();
  if (c.source.kind == SourceKind::kRos2) {
    const std::pair<const char*, const std::string*> topics[] = {
        {"color_topic", &c.source.color_topic}, {"depth_topic", &c.source.depth_topic},
        {"camera_info_topic", &c.source.camera_info_topic}, {"imu_topic", &c.source.imu_topic},
        {"wheels_topic", &c.source.wheels_topic}};
    for (const auto& [key, topic] : topics) {
      if (topic->empty()) continue;
      try {
        server::live::dds_topic_name(*topic, c.dds.robot_name);
      } catch (const std::invalid_argument& e) {
        Reader::fail(std::string("source.") + key, std::string("is invalid: ") + e.what());
      }
    }
  }
  return c;
}

Config load_config_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError("config: cannot read " + path.string());
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return parse_config(text.str());
  } catch (const ConfigError& e) {
    throw ConfigError(path.string() + ": " + e.what());
  }
}

std::string usage() {
  return "usage: robotd [--config FILE] [--listen HOST:PORT] [--token TOKEN] [--robot-name NAME]\n"
         "              [--dds-domain N] [--version]\n"
         "  the token may also come from the environment variable ROBOTD_TOKEN\n"
         "  (precedence: flag > ROBOTD_TOKEN > config file); see docs/config.md\n";
}

CommandLine parse_command_line(int argc, const char* const* argv) {
  CommandLine cl;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* flag) -> std::string {
      if (i + 1 >= argc) throw ConfigError(std::string(flag) + " needs a value\n" + usage());
      return argv[++i];
    };
    if (a == "--config") cl.config_path = value("--config");
    else if (a == "--listen") cl.listen = value("--listen");
    else if (a == "--token") cl.token = value("--token");
    else if (a == "--robot-name") cl.robot_name = value("--robot-name");
    else if (a == "--dds-domain") {
      const std::string v = value("--dds-domain");
      const bool digits = !v.empty() && v.size() <= 3 && std::all_of(v.begin(), v.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
      if (!digits || std::stoi(v) > 232) throw ConfigError("--dds-domain: \"" + v + "\" is not a domain id 0..232");
      cl.dds_domain = std::stoi(v);
    }
    else if (a == "--version") cl.version = true;
    else if (a == "--help" || a == "-h") cl.help = true;
    else throw ConfigError("unknown argument '" + a + "'\n" + usage());
  }
  return cl;
}

Config resolve_config(const CommandLine& cl, const char* env_token) {
  Config c = cl.config_path ? load_config_file(*cl.config_path) : Config();
  if (env_token != nullptr && *env_token != '\0') c.api.token = env_token;
  if (cl.token) c.api.token = *cl.token;
  if (cl.listen) c.api.listen = *cl.listen;
  if (cl.dds_domain) c.dds.domain_id = *cl.dds_domain;
  if (cl.robot_name) {
    try {
      server::dds::validate_robot_name(*cl.robot_name);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(std::string("--robot-name: ") + e.what());
    }
    c.dds.robot_name = *cl.robot_name;
  }
  return c;
}

std::string effective_token_file(const Config& config, const char* xdg_state_home, const char* home) {
  if (config.api.token_file) return *config.api.token_file;
  if (xdg_state_home != nullptr && *xdg_state_home == '/') return std::string(xdg_state_home) + "/robotd/token";
  if (home != nullptr && *home != '\0') return std::string(home) + "/.local/state/robotd/token";
  return "";
}

namespace {

bool valid_token(const std::string& t) {
  if (t.empty() || t.size() > 256) return false;
  return std::all_of(t.begin(), t.end(), [](char ch) { return ch > ' ' && ch < 127; });
}

}  // namespace

TokenOrigin ensure_token(Config& config, const std::string& token_file, std::string* warning) {
  if (!config.api.token.empty()) return TokenOrigin::kGiven;
  namespace fs = std::filesystem;
  if (!token_file.empty()) {
    std::error_code ec;
    if (fs::exists(token_file, ec)) {
      std::ifstream in(token_file, std::ios::binary);
      std::string t;
      if (!in || !std::getline(in, t)) throw ConfigError("api.token_file: cannot read " + token_file);
      if (!t.empty() && t.back() == '\r') t.pop_back();
      if (!valid_token(t))
        throw ConfigError("api.token_file: " + token_file +
                          " does not hold a token (1-256 printable characters, no spaces); fix or delete it");
      config.api.token = t;
      return TokenOrigin::kLoaded;
    }
  }
  std::random_device rd;
  static const char* hex = "0123456789abcdef";
  std::string t;
  for (int i = 0; i < 32; ++i) t += hex[rd() & 15u];
  config.api.token = t;
  if (!token_file.empty()) {
    std::error_code ec;
    const fs::path path(token_file);
    if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
    const fs::path tmp = path.string() + ".tmp";
    bool ok = false;
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      out << t << "\n";
      ok = static_cast<bool>(out.flush());
    }
    if (ok) {
      fs::permissions(tmp, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::replace, ec);
      fs::rename(tmp, path, ec);
      ok = !ec;
    }
    if (!ok) {
      fs::remove(tmp, ec);
      if (warning) *warning = "cannot save the generated token to " + token_file + ": it is valid for this run only";
    }
  }
  return TokenOrigin::kGenerated;
}

std::vector<std::string> describe(const Config& c) {
  std::vector<std::string> lines;
  auto num = [](double x) {
    std::ostringstream s;
    s << x;
    return s.str();
  };
  auto add = [&](const std::string& k, const std::string& v) { lines.push_back(k + " = " + v); };
  add("source.kind", to_string(c.source.kind));
  add("source.scenario", c.source.scenario);
  add("source.seed", std::to_string(c.source.seed));
  add("source.speed_factor", num(c.source.speed_factor) + " x real time");
  add("source.render", c.source.render ? "true" : "false");
  add("source.dataset_path", c.source.dataset_path.empty() ? "(none)" : c.source.dataset_path);
  add("source.replay_rate", num(c.source.replay_rate) + " x real time");
  const SourceConfig& src = c.source;
  if (src.kind == SourceKind::kRos2 || src.kind == SourceKind::kV4l2) {
    add("source.calibration_path", src.calibration_path.empty() ? "(none: built-in defaults)" : src.calibration_path);
    add("source.pair_tolerance_s", num(src.pair_tolerance_s) + " s");
    add("source.stream_timeout_s", num(src.stream_timeout_s) + " s");
  }
  if (src.kind == SourceKind::kRos2) {
    const auto topic = [](const std::string& t) { return t.empty() ? std::string("(off)") : t; };
    add("source.color_topic", topic(src.color_topic));
    add("source.depth_topic", topic(src.depth_topic));
    add("source.camera_info_topic", topic(src.camera_info_topic) + (src.camera_info_topic.empty() ? " (intrinsics from the calibration)" : ""));
    add("source.imu_topic", topic(src.imu_topic));
    add("source.wheels_topic", topic(src.wheels_topic) + (c.drive.transport != Transport::kSim && !src.wheels_topic.empty()
                                                              ? " (not used: the CAN drive gives the wheels)" : ""));
    add("source.left_wheel_joint", src.left_wheel_joint);
    add("source.right_wheel_joint", src.right_wheel_joint);
    add("source.reliable", src.reliable ? "true" : "false (best effort)");
    add("source.max_stamp_age_s", num(src.max_stamp_age_s) + " s");
    add("source.max_stamp_lead_s", num(src.max_stamp_lead_s) + " s");
  }
  if (src.kind == SourceKind::kV4l2) {
    add("source.color_device", src.color_device);
    add("source.depth_device", src.depth_device.empty() ? "(none)" : src.depth_device);
    add("source.width", std::to_string(src.width) + " px");
    add("source.height", std::to_string(src.height) + " px");
    add("source.fps", num(src.fps) + " Hz");
    add("source.depth_scale", num(src.depth_scale) + " units/m");
    add("source.depth_registered", src.depth_registered ? "true" : "false");
  }
  add("pipeline", to_string(c.pipeline));
  const bool visual = c.pipeline != Pipeline::kOdometry;
  add("slam.loop", !visual ? std::string(c.slam.loop ? "true" : "false") + " (unused: the odometry has no loop closure)"
                           : c.slam.loop ? "true" : "false");
  add("slam.load_map", c.slam.load_map.empty() ? "(none)" : c.slam.load_map);
  add("slam.save_map", c.slam.save_map.empty() ? "(none)" : c.slam.save_map + " (written on stop and on POST /slam/map/save)");
  add("drive.transport", to_string(c.drive.transport));
  add("drive.interface", c.drive.interface);
  add("drive.udp_bind", c.drive.udp_bind);
  add("drive.udp_peer", c.drive.udp_peer.empty() ? "(none)" : c.drive.udp_peer);
  add("drive.left_node_id", std::to_string(c.drive.left_node_id));
  add("drive.right_node_id", std::to_string(c.drive.right_node_id));
  add("drive.wheel_radius_m",
      c.drive.wheel_radius_m ? num(*c.drive.wheel_radius_m) + " m" : "(from the source's calibration)");
  add("drive.track_width_m",
      c.drive.track_width_m ? num(*c.drive.track_width_m) + " m" : "(from the source's calibration)");
  add("drive.max_linear_mps", num(c.drive.max_linear_mps) + " m/s");
  add("drive.max_angular_radps", num(c.drive.max_angular_radps) + " rad/s");
  add("drive.watchdog_s", num(c.drive.watchdog_s) + " s");
  add("api.listen", c.api.listen);
  add("api.token", c.api.token.empty() ? "(none yet: generated)" : "(set, " + std::to_string(c.api.token.size()) + " characters)");
  add("api.token_file", !c.api.token_file ? "(default: $XDG_STATE_HOME/robotd/token or ~/.local/state/robotd/token)"
                         : c.api.token_file->empty() ? "(none: a generated token is not kept)" : *c.api.token_file);
  add("api.doc_root", c.api.doc_root);
  add("dds.enabled", c.dds.enabled ? "true" : "false");
  add("dds.domain_id", std::to_string(c.dds.domain_id));
  add("dds.robot_name", c.dds.robot_name + " (topics rt/" + c.dds.robot_name + "/...)");
  add("dds.config", c.dds.config.empty() ? "(none: CYCLONEDDS_URI or Cyclone's defaults)"
                    : c.dds.config.size() > 120 ? c.dds.config.substr(0, 120) + "..." : c.dds.config);
  add("logging.level", to_string(c.log_level));
  add("nav.enabled", c.nav_enabled ? "true" : "false");
  add("output.trajectory_path", c.trajectory_path ? *c.trajectory_path : "(none)");
  return lines;
}

}  // namespace server::daemon
