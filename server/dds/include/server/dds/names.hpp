#pragma once
/// @file
/// The DDS bridge's error type and ROS 2 naming rules (no Cyclone, no server_core here: shared by
/// the bridge, robotd's config and dds_echo).

#include <stdexcept>
#include <string>
#include <string_view>

namespace server::dds {

/// DDS could not be brought up (bad Cyclone configuration, no usable interface, bad name...).
class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws std::invalid_argument unless `name` is a valid robot namespace (see BridgeOptions).
void validate_robot_name(std::string_view name);
/// The DDS topic name ROS 2 uses for /<robot_name>/<leaf>: "rt/<robot_name>/<leaf>".
std::string ros_topic_name(std::string_view robot_name, std::string_view leaf);

}  // namespace server::dds
